"""Headless Chromium on a local HTML page: a screenshot (PNG) or the rendered DOM.

For what a user sees of a run's ``recording.html`` (Meshcat, WebGL) and ``report.html``: the
browser test (tests/scenarios/test_browser.py) and pictures made from recordings. Debian's
``chromium`` with software WebGL (SwiftShader), no GPU and no display, ``--no-sandbox`` (runs
as root in containers), a profile folder of its own per call (two Chromiums on one profile fail
silently). The page gets `budget_ms` of virtual time to load and play; ``--timeout`` stops it
after 30 s of real time. A Chromium that hangs past that anyway is killed at `CALL_TIMEOUT` and
tried again with a fresh profile, up to `ATTEMPTS` times: measured 2026-12-20 on a quiet
machine, a call took 4.9 s and the one before it hung past 150 s, and a clean-clone CI lost
both of its two 150 s attempts once in three runs.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from hoap_drake.errors import DataError

FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=angle",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
         "--no-first-run", "--disable-extensions", "--timeout=30000")
#: Wall-clock limit of one Chromium call, s, and how many calls a page gets.
CALL_TIMEOUT = 60.0
ATTEMPTS = 4


def find_chromium() -> str | None:
    """The Chromium executable on PATH (``chromium`` or ``chromium-browser``), else None."""
    return next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser")) if p),
                None)


def _run(page: Path, args: list[str], budget_ms: int) -> subprocess.CompletedProcess:
    chromium = find_chromium()
    if chromium is None:
        raise DataError("headless Chromium is not installed (Debian: apt-get install chromium; "
                        "`bash scripts/bootstrap.sh test` installs it)")
    page = Path(page).resolve()
    if not page.is_file():
        raise DataError(f"{page}: no such page")
    for _ in range(ATTEMPTS):
        with tempfile.TemporaryDirectory(prefix="hoap-drake-chromium-") as profile:
            try:
                r = subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}",
                                    f"--virtual-time-budget={int(budget_ms)}", *args,
                                    page.as_uri()], capture_output=True, text=True,
                                   timeout=CALL_TIMEOUT)
            except subprocess.TimeoutExpired:
                continue
        if r.returncode != 0:
            raise DataError(f"chromium failed on {page} (exit {r.returncode}): "
                            f"{' '.join(r.stderr.split()[-40:])}")
        return r
    raise DataError(f"chromium did not finish on {page} in {CALL_TIMEOUT:g} s, {ATTEMPTS} times")


def screenshot(page: Path, png: Path, size=(800, 600), budget_ms: int = 3000) -> Path:
    """A `size` (width, height in pixels) screenshot of `page` into `png`; returns its path."""
    png = Path(png).resolve()
    _run(page, [f"--window-size={int(size[0])},{int(size[1])}", f"--screenshot={png}"],
         budget_ms)
    if not png.is_file():
        raise DataError(f"chromium wrote no screenshot of {page} to {png}")
    return png


def rendered_dom(page: Path, budget_ms: int = 3000) -> str:
    """The DOM of `page` after it loaded and ran (e.g. Meshcat's control panel, listing the
    scene tree)."""
    return _run(page, ["--window-size=800,600", "--dump-dom"], budget_ms).stdout
