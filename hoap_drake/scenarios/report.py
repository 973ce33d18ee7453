"""`report.html`: one self-contained page per run, beside its `summary.json`.

What happened at a glance, readable offline and without the JSON: the scenario and its
description, success or the failure sentence (or how far a run cut short by ``--duration``
got), the run's times and seed, the metrics as tables
(the scalar ones first, each nested group folded under its name), every plot of the run inline
(PNG as base64 data), and a relative link to ``recording.html`` when the run recorded one. No
script, no external file, no network. `write_report` is called by the runner for every run
(station scenarios and standalone tasks alike), after the task wrote its outputs.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

from hoap_drake.io import write_text_atomic

#: The summary's keys shown in the run table, with their labels and units.
_RUN_FIELDS = (("seed", "seed root", ""), ("sim_time_s", "simulated time", "s"),
               ("wall_time_s", "wall time", "s"), ("realtime_factor", "real-time factor", ""))
#: How many entries of a list metric the page shows.
_LIST_SHOWN = 12

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222;
       padding: 0 1em; }
h1 { margin-bottom: 0.2em; }
.status { display: inline-block; padding: 0.3em 0.8em; border-radius: 0.3em; font-weight: bold; }
.ok { background: #d8f0d8; color: #145214; }
.failed { background: #f6d5d5; color: #7a1010; }
.cut { background: #f6ecc8; color: #6a4a00; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.7em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #555; font-size: 0.9em; }
details { margin: 0.3em 0; }
"""


def _format(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value).lower() if value is not None else "null"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}" if value != 0 else "0"
    if isinstance(value, (list, tuple)):
        shown = ", ".join(_format(v) for v in value[:_LIST_SHOWN])
        more = f", ... ({len(value)} values)" if len(value) > _LIST_SHOWN else ""
        return f"[{shown}{more}]"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {_format(v)}" for k, v in value.items())
    return str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _rows(items) -> str:
    out = []
    for key, value in items:
        cls = ' class="num"' if _is_number(value) else ""
        out.append(f"<tr><td>{html.escape(str(key))}</td><td{cls}>"
                   f"{html.escape(_format(value))}</td></tr>")
    return "<table>\n" + "\n".join(out) + "\n</table>"


def _metrics_html(metrics: dict) -> str:
    flat = [(k, v) for k, v in metrics.items() if not isinstance(v, dict)]
    nested = [(k, v) for k, v in metrics.items() if isinstance(v, dict)]
    parts = [_rows(flat)] if flat else []
    for key, group in nested:
        parts.append(f"<details><summary>{html.escape(str(key))} ({len(group)} entries)"
                     f"</summary>{_metrics_html(group)}</details>")
    return "\n".join(parts) or "<p>(no metrics)</p>"


def _plot_html(out_dir: Path, relative: str) -> str:
    path = out_dir / relative
    caption = html.escape(relative)
    if not path.is_file():
        return f"<p>plot {caption}: the file is missing</p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{caption}" src="data:image/png;base64,{data}">'
            f"<figcaption>{caption}</figcaption></figure>")


def report_html(summary: dict, out_dir: Path, description: str = "") -> str:
    """The page of the run whose `summary` (`summary.json`'s dict) and outputs are in
    `out_dir`."""
    out_dir = Path(out_dir)
    name = str(summary.get("scenario", "run"))
    if summary.get("success") and summary.get("truncated"):
        planned = summary.get("planned_duration_s")
        verdict = summary.get("task_failure_at_stop")
        status = ('<span class="status cut">stopped early: '
                  f'{_format(summary.get("sim_time_s"))} of {_format(planned)} s simulated'
                  f'{"; at the stop: " + html.escape(str(verdict)) if verdict else ""}</span>')
    elif summary.get("success"):
        status = '<span class="status ok">succeeded</span>'
    else:
        failure = summary.get("failure") or "failed"
        status = f'<span class="status failed">FAILED: {html.escape(str(failure))}</span>'
    run_rows = [(label + (f" ({unit})" if unit else ""), summary[key])
                for key, label, unit in _RUN_FIELDS if key in summary]
    recording = out_dir / "recording.html"
    link = (f'<p><a href="recording.html">Open the recording</a> (Meshcat, plays in the '
            f'browser; {recording.stat().st_size / 1e6:.1f} MB)</p>'
            if recording.is_file() else "<p>No recording (run without --no-record to get "
                                         "one).</p>")
    plots = summary.get("plots", [])
    figures = "\n".join(_plot_html(out_dir, p) for p in plots) or "<p>(no plots)</p>"
    description_html = f"<p>{html.escape(description)}</p>" if description else ""
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>hoap-drake: {html.escape(name)}</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>{html.escape(name)}</h1>
{description_html}
<p id="status">{status}</p>
{link}
<h2>Run</h2>
{_rows(run_rows)}
<h2>Metrics</h2>
{_metrics_html(summary.get("metrics", {}))}
<h2>Plots</h2>
{figures}
<p><small>Written by hoap-drake beside summary.json (the same numbers, in full).</small></p>
</body>
</html>
"""


def write_report(out_dir: Path, summary: dict, description: str = "") -> Path:
    """Writes ``report.html`` into `out_dir` (`report_html`); returns its path."""
    out_dir = Path(out_dir)
    return write_text_atomic(out_dir / "report.html", report_html(summary, out_dir, description))
