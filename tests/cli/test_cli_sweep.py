"""`hoap-drake sweep` (`hoap_drake.cli.sweep`): a tiny sweep of `standing` (2 durations x 2
perturbations), serial against a 2-worker Dask LocalCluster (identical rows but the wall
times), resume, a task that raises, bad grids and bad resume folders (one line, nothing run)."""

import argparse
import csv
import json
import time

import pytest

from hoap_drake.cli import sweep as sweep_cli
from hoap_drake.errors import ConfigError
from hoap_drake.parallel import make_executor

GRID = ["simulation_duration=0.2,0.3", "robot.initial_joint_noise=0.0,0.001"]


def _run(argv):
    parser = argparse.ArgumentParser(prog="hoap-drake")
    sweep_cli.add_subcommands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def _grid_args(grid=GRID):
    return [a for g in grid for a in ("--grid", g)]


def _timeless(rows):
    return [{k: v for k, v in r.items() if k not in sweep_cli.TIMING_FIELDS} for r in rows]


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "serial"
    assert _run(["sweep", "standing", *_grid_args(), "--out", str(out), "--quiet",
                 "--metric", "cop_margin_min_m"]) == 0
    return out


@pytest.fixture(scope="module")
def cluster():
    with make_executor("dask", 2) as executor:
        yield executor


def test_serial_sweep_writes_rows_csv_and_plot(serial_sweep):
    data = json.loads((serial_sweep / "sweep.json").read_text())
    assert data["scenario"] == "standing"
    assert data["grid"] == [["simulation_duration", ["0.2", "0.3"]],
                            ["robot.initial_joint_noise", ["0.0", "0.001"]]]
    rows = data["rows"]
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert [tuple(r["overrides"].values()) for r in rows] == [
        (0.2, 0.0), (0.2, 0.001), (0.3, 0.0), (0.3, 0.001)]
    assert all(r["success"] and r["error"] is None for r in rows)
    assert [r["sim_time_s"] for r in rows] == pytest.approx([0.2, 0.2, 0.3, 0.3])
    # Metrics flattened to scalars: a per-joint mapping becomes one column per joint.
    assert "peak_torque_ratio.RLEG_JOINT4" in rows[0]["metrics"]
    assert all(not isinstance(v, (dict, list)) for v in rows[0]["metrics"].values())
    # The perturbation changes the run; the zero-noise runs start alike.
    assert rows[0]["metrics"] != rows[1]["metrics"]
    with open(serial_sweep / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 and table[1]["robot.initial_joint_noise"] == "0.001"
    assert float(table[3]["metrics.cop_margin_min_m"]) == rows[3]["metrics"]["cop_margin_min_m"]
    assert (serial_sweep / "sweep.png").stat().st_size > 0
    assert (serial_sweep / "runs" / "0003" / "summary.json").is_file()


def test_dask_rows_equal_serial_rows(serial_sweep, cluster, tmp_path):
    result = sweep_cli.sweep("standing", GRID, out=tmp_path / "dask", executor=cluster)
    assert result["ran"] == 4 and result["errors"] == 0
    serial = json.loads((serial_sweep / "sweep.json").read_text())["rows"]
    dask_rows = json.loads((tmp_path / "dask" / "sweep.json").read_text())["rows"]
    assert _timeless(dask_rows) == _timeless(serial)


def test_resume_runs_only_the_missing_rows(serial_sweep, tmp_path):
    import shutil

    out = tmp_path / "partial"
    shutil.copytree(serial_sweep, out)
    data = json.loads((out / "sweep.json").read_text())
    full = data["rows"]
    data["rows"] = [full[0], full[2]]   # as if stopped after two runs
    (out / "sweep.json").write_text(json.dumps(data))
    result = sweep_cli.sweep("standing", GRID, resume=out)
    assert result["ran"] == 2
    assert _timeless(json.loads((out / "sweep.json").read_text())["rows"]) == _timeless(full)
    assert sweep_cli.sweep("standing", GRID, resume=out)["ran"] == 0


def test_a_task_that_raises_is_recorded_and_the_sweep_goes_on(monkeypatch, tmp_path):
    real = sweep_cli.run_point

    def flaky(task):
        if task.index == 1:
            raise RuntimeError("the worker's plant\nexploded")
        return real(task)

    monkeypatch.setattr(sweep_cli, "run_point", flaky)
    out = tmp_path / "flaky"
    assert _run(["sweep", "standing", "--grid", "simulation_duration=0.1,0.15,0.2", "--out",
                 str(out), "--quiet"]) == 1
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [r["success"] for r in rows] == [True, False, True]
    assert rows[1]["error"] == "RuntimeError: the worker's plant exploded"
    # Resume retries the row that raised.
    monkeypatch.setattr(sweep_cli, "run_point", real)
    assert sweep_cli.sweep("standing", ["simulation_duration=0.1,0.15,0.2"],
                           resume=out)["ran"] == 1


@pytest.mark.parametrize("grid, message", [
    (["robot.no_such_field=1,2"], "grid point robot.no_such_field=1: .*unknown"),
    (["simulation_duration=0.2,fast"], "grid point simulation_duration=fast: .*float"),
    (["simulation_duration"], "expected FIELD=V1,V2"),
    (["random_seed=3:3"], "range 3:3 is empty"),
    (["random_seed=1,1"], "repeated"),
    (["random_seed=1", "random_seed=2"], "already a grid axis"),
])
def test_bad_grid_is_one_line_before_any_run(grid, message, tmp_path):
    with pytest.raises(ConfigError, match=message) as e:
        sweep_cli.sweep("standing", grid, out=tmp_path / "bad")
    assert "\n" not in str(e.value)
    assert not (tmp_path / "bad").exists()


def test_bad_grid_exit_status_through_main(tmp_path, capsys):
    from hoap_drake.cli import main

    assert main(["sweep", "standing", "--grid", "robot.nope=1", "--out",
                 str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hoap-drake: error: sweep grid point robot.nope=1") and "\n" not in err


def test_resume_refuses_another_scenario_or_grid(serial_sweep):
    with pytest.raises(ConfigError, match="different grid") as e:
        sweep_cli.sweep("standing", ["simulation_duration=0.2,0.4", GRID[1]],
                        resume=serial_sweep)
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="scenario 'standing', not 'sway'"):
        sweep_cli.sweep("sway", GRID, resume=serial_sweep)
    with pytest.raises(ConfigError, match="already holds a sweep"):
        sweep_cli.sweep("standing", GRID, out=serial_sweep)


def test_grid_parsing():
    assert sweep_cli.parse_grid(["random_seed=0:3", "task.x=[1, 2],[3, 4]"]) == [
        ("random_seed", ["0", "1", "2"]), ("task.x", ["[1, 2]", "[3, 4]"])]
    assert sweep_cli.grid_points([("a", ["1", "2"]), ("b", ["x", "y"])]) == [
        ["a=1", "b=x"], ["a=1", "b=y"], ["a=2", "b=x"], ["a=2", "b=y"]]
    assert sweep_cli.flatten({"a": {"b": 1}, "c": [2, {"d": None}]}) == {
        "a.b": 1, "c.0": 2, "c.1.d": None}


def test_an_unreachable_scheduler_is_one_line_within_seconds(tmp_path, capsys):
    from hoap_drake.cli import main

    out = tmp_path / "nowhere"
    start = time.perf_counter()
    assert main(["sweep", "standing", "--grid", "random_seed=0,1", "--scheduler",
                 "tcp://127.0.0.1:9", "--out", str(out)]) == 2
    assert time.perf_counter() - start < 15.0
    err = capsys.readouterr().err.strip()
    assert "no scheduler answered at tcp://127.0.0.1:9" in err and "\n" not in err, err
    assert not out.exists()   # nothing written: the same --out works once a scheduler is up


def test_an_output_folder_that_is_a_file_is_one_line(tmp_path):
    bad = tmp_path / "file"
    bad.write_text("x")
    with pytest.raises(ConfigError, match="--out .*not a folder") as e:
        sweep_cli.sweep("standing", ["random_seed=0,1"], out=bad)
    assert "\n" not in str(e.value)
