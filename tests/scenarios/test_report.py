"""report.html (hoap_drake/scenarios/report.py): self-contained (no script, no external file or
address: every plot inline, and the PNG bytes decode back equal), the status and the metrics of
the summary, the recording linked only when there is one, text escaped, and the runner writing it
for a short run (a recorded run in a browser: tests/scenarios/test_browser.py)."""

import base64
import re
from html.parser import HTMLParser

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from hoap_drake.scenarios.report import report_html, write_report  # noqa: E402


class _Page(HTMLParser):
    """The page's tags, attributes and table cells."""

    def __init__(self):
        super().__init__()
        self.tags, self.cells, self._cell = [], [], None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "td":
            self._cell = ""

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.cells.append(self._cell)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def _parse(text) -> _Page:
    page = _Page()
    page.feed(text)
    return page


@pytest.fixture
def run_dir(tmp_path):
    (tmp_path / "plots").mkdir()
    for name in ("a", "b"):
        fig, ax = plt.subplots(figsize=(2, 1.5))
        ax.plot([0, 1], [0, 1 if name == "a" else -1])
        fig.savefig(tmp_path / "plots" / f"{name}.png")
        plt.close(fig)
    return tmp_path


def _summary(**changes):
    summary = {"scenario": "walk", "seed": 3, "sim_time_s": 12.0, "wall_time_s": 30.5,
               "realtime_factor": 0.39, "success": True, "failure": None,
               "metrics": {"steps_taken": 12, "cop_margin_min_m": 0.01234567,
                           "fell": False, "peak_torque_ratio": {"RLEG_JOINT4": 0.8},
                           "series": list(range(40))},
               "plots": ["plots/a.png", "plots/b.png"]}
    summary.update(changes)
    return summary


def test_plots_inline_and_nothing_external(run_dir):
    text = report_html(_summary(), run_dir)
    page = _parse(text)
    images = [a["src"] for t, a in page.tags if t == "img"]
    assert len(images) == 2
    for src, name in zip(images, ("a", "b")):
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]) == (run_dir / "plots" / f"{name}.png"
                                                          ).read_bytes()
    assert not any(t in ("script", "link", "iframe") for t, _ in page.tags)
    refs = [a.get("href") or a.get("src") for _, a in page.tags if a.get("href") or a.get("src")]
    assert all(r.startswith("data:") for r in refs)  # no recording here: nothing to link
    assert not re.search(r"https?://", text)


def test_status_metrics_and_recording_link(run_dir):
    (run_dir / "recording.html").write_text("<html></html>")
    path = write_report(run_dir, _summary(), "HOAP-3 walks 12 steps")
    assert path == run_dir / "report.html"
    text = path.read_text()
    page = _parse(text)
    assert [a["href"] for t, a in page.tags if t == "a"] == ["recording.html"]  # relative
    assert "succeeded" in text and "HOAP-3 walks 12 steps" in text
    cells = page.cells
    assert cells[cells.index("steps_taken") + 1] == "12"
    assert cells[cells.index("cop_margin_min_m") + 1] == "0.01235"
    assert cells[cells.index("RLEG_JOINT4") + 1] == "0.8"  # the nested group, folded
    assert cells[cells.index("fell") + 1] == "false"
    assert "(40 values)" in cells[cells.index("series") + 1]
    assert cells[cells.index("simulated time (s)") + 1] == "12"


def test_failure_is_shown_escaped(run_dir):
    text = report_html(_summary(success=False, failure="fell at t = 1.2 s: <torso> & more"),
                       run_dir)
    assert "FAILED: fell at t = 1.2 s: &lt;torso&gt; &amp; more" in text
    assert "<torso>" not in text


def test_a_cut_short_run_says_so(run_dir):
    text = report_html(_summary(sim_time_s=2.0, truncated=True, planned_duration_s=12.0,
                                task_failure_at_stop="took 1 of 12 steps"), run_dir)
    assert "stopped early: 2 of 12 s simulated; at the stop: took 1 of 12 steps" in text
    assert "succeeded" not in text


def test_a_missing_plot_is_named(run_dir):
    text = report_html(_summary(plots=["plots/a.png", "plots/gone.png"]), run_dir)
    assert "plots/gone.png: the file is missing" in text
    assert text.count("<img") == 1


def test_the_runner_writes_the_report_beside_the_summary(tmp_path):
    """`run_scenario` (the one place every run goes through) writes report.html from the
    summary it returns; without a recording the page says so and links nothing."""
    import json

    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.runner import RunOptions, run_scenario

    scenario = load_scenario(resolve_scenario("standing")[1])
    scenario.simulation_duration = 0.05
    out = tmp_path / "run"
    summary = run_scenario(scenario, "standing", out, record=False,
                           options=RunOptions(cache_dir=None))
    assert json.loads((out / "summary.json").read_text())["success"] is summary["success"]
    text = (out / "report.html").read_text()
    assert "<h1>standing</h1>" in text and "succeeded" in text
    assert "No recording" in text and "href=" not in text
    page = _parse(text)
    assert len([a for t, a in page.tags if t == "img"]) == len(summary["plots"]) > 0
    cells = page.cells
    assert cells[cells.index("total_mass_kg") + 1] == f"{summary['metrics']['total_mass_kg']:.4g}"
