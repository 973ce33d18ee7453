"""Session-wide test settings: the prepare cache (identification, learning) goes to a fresh
folder of the session, never to the user's ~/.cache."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _prepare_cache(tmp_path_factory):
    old = os.environ.get("HOAP_DRAKE_CACHE")
    os.environ["HOAP_DRAKE_CACHE"] = str(tmp_path_factory.mktemp("prepare_cache"))
    yield
    if old is None:
        os.environ.pop("HOAP_DRAKE_CACHE", None)
    else:
        os.environ["HOAP_DRAKE_CACHE"] = old
