"""Scenario kinds: which module loads and runs a scenario file.

A scenario file is a robot simulation (`hoap_drake.scenarios.config.Scenario`, the default) or,
when its first key is ``kind: NAME``, a run of another kind whose module loads its own typed
schema and writes the outputs DESIGN.md lists. A kind's module provides:

- ``load(path) -> config``: the file as its typed config; `ConfigError` naming the file and
  field when it is invalid;
- ``describe(config) -> str``: one line for `hoap-drake list`;
- ``run(config, name, out_dir, *, seed=None, duration=None, quiet=True, record=None) -> dict``:
  runs it and writes ``summary.json`` (with ``scenario``, ``seed``, ``success``, ``failure``,
  ``metrics``), ``plots/*.png``, ``logs.npz`` and, where there is something to show,
  ``recording.html``; returns the summary;
- optionally ``build_diagram(config) -> Diagram``, for `hoap-drake diagram`.
"""

import importlib
from pathlib import Path

import yaml

from hoap_drake.errors import ConfigError

ROBOT = "robot"

#: kind -> module path.
KINDS = {
    "fractional": "hoap_drake.control.experiment",
    "perception": "hoap_drake.perception.scenario",
}


class _TagTolerantLoader(yaml.SafeLoader):
    """A safe loader that reads Drake's YAML tags (``!Rpy``, ``!UniformDiscrete``...) as plain
    values: only the top-level ``kind`` matters here."""


_TagTolerantLoader.add_multi_constructor(
    "!", lambda loader, suffix, node: (loader.construct_mapping(node) if isinstance(node, yaml.MappingNode)
                                        else loader.construct_sequence(node) if isinstance(node, yaml.SequenceNode)
                                        else loader.construct_scalar(node)))


def scenario_kind(path: Path) -> str:
    """The file's ``kind`` (``robot`` when it has none)."""
    try:
        data = yaml.load(Path(path).read_text(), Loader=_TagTolerantLoader)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(e).split())}") from e
    except OSError as e:
        raise ConfigError(f"scenario file {path} cannot be read: {e.strerror}") from e
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a scenario file must be a YAML mapping of fields")
    kind = data.get("kind", ROBOT)
    if kind != ROBOT and kind not in KINDS:
        raise ConfigError(f"{path}: kind {kind!r} is not one of {', '.join([ROBOT, *KINDS])}")
    return kind


def kind_module(kind: str):
    """The module that loads and runs scenarios of `kind`."""
    return importlib.import_module(KINDS[kind])
