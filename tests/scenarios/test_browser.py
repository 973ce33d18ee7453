"""What a user sees, in a real browser: headless Chromium (Debian's ``chromium``, WebGL by
SwiftShader) opens the ``recording.html`` and ``report.html`` of a short recorded run.

- The recording renders the robot: in the middle of a screenshot, many pixels have the meshes'
  right (red) and left (blue) tints, where an empty Meshcat page has almost none (the control,
  so the check can fail); and Meshcat's scene tree (its control panel, in the DOM) holds every
  HOAP-3 mesh link, the floor and the contact forces.
- The report renders its status badge and its plots (the PNGs' line colour), and links to the
  recording beside it.

Chromium runs through `hoap_drake.headless_browser`. Skipped, with the reason, where Chromium
is absent (`bash scripts/bootstrap.sh test` installs it).
"""

import html
import re

import matplotlib.image
import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from hoap_drake.cli import main
from hoap_drake.headless_browser import find_chromium, rendered_dom, screenshot
from hoap_drake.robot.urdf import MESH_LINKS

pytestmark = pytest.mark.skipif(
    find_chromium() is None, reason="headless Chromium is not installed (Debian: apt-get "
                                    "install chromium; `bash scripts/bootstrap.sh test` "
                                    "installs it)")


def _screenshot(tmp_path, page, size=(800, 600)) -> np.ndarray:
    png = screenshot(page, tmp_path / f"{page.stem}.png", size)
    return matplotlib.image.imread(png)[..., :3]


def _tinted_pixels(image) -> tuple[int, int]:
    """Pixels of the red (right) and blue (left) mesh tints in the picture's middle."""
    h, w, _ = image.shape
    C = image[int(0.2 * h):int(0.8 * h), int(0.25 * w):int(0.75 * w)]
    R, G, B = C[..., 0], C[..., 1], C[..., 2]
    red = np.count_nonzero((R > G + 0.08) & (R > B + 0.08))
    blue = np.count_nonzero((B > R + 0.08) & (B > G + 0.03))
    return red, blue


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser") / "standing"
    assert main(["run", "standing", "--out", str(out), "--set", "simulation_duration=0.3",
                 "--quiet"]) == 0
    return out


def test_the_recording_shows_the_robot(run, tmp_path):
    red, blue = _tinted_pixels(_screenshot(tmp_path, run / "recording.html"))
    empty = tmp_path / "empty.html"
    empty.write_text(Meshcat(MeshcatParams(host="localhost", port=0)).StaticHtml())
    red0, blue0 = _tinted_pixels(_screenshot(tmp_path, empty))
    assert red0 < 400 and blue0 < 400, (red0, blue0)  # the control: axes only
    # The robot, framed by the scenario's view: both sides, each a few thousand pixels of
    # 800 x 600 (about 9600 red and 4100 blue when measured with the shipped view).
    assert red > 1500 and blue > 1000, (red, blue)


def test_the_recordings_scene_holds_the_robot_floor_and_forces(run, tmp_path):
    dom = rendered_dom(run / "recording.html")
    titles = {html.unescape(t) for t in re.findall(r'class="title">([^<]*)<', dom)}
    assert {"hoap3", "floor", "contact_forces"} <= titles
    assert set(MESH_LINKS) <= titles
    assert "Animations" in titles  # the recording's player


def test_the_report_shows_status_and_plots_and_links_the_recording(run, tmp_path):
    report = run / "report.html"
    image = _screenshot(tmp_path, report, size=(1000, 2400))
    pixels = (image * 255).round().astype(int)
    badge = np.all(np.abs(pixels - [216, 240, 216]) <= 3, axis=-1)  # "succeeded"
    assert np.count_nonzero(badge) > 500
    line = np.all(np.abs(pixels - [31, 119, 180]) <= 12, axis=-1)  # matplotlib's first line
    assert np.count_nonzero(line) > 300
    text = report.read_text()
    assert 'href="recording.html"' in text and (run / "recording.html").is_file()
