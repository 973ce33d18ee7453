"""The `perception` scenario: loading, bad files, a whole run with its outputs, the CLI hook."""

import argparse
import json

import numpy as np
import pytest

from hoap_drake import cli
from hoap_drake.cli import perception as commands
from hoap_drake.errors import ConfigError, DataError
from hoap_drake.perception.environment import load_environment
from hoap_drake.planning.rrt import PlanningError
from hoap_drake.scenarios import perception
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario
from hoap_drake.scenarios.runner import run_scenario

SHIPPED = SIMS_DIR / "perception.yaml"
TEXT = SHIPPED.read_text()


def test_shipped_file_loads_as_its_task():
    s = load_scenario(SHIPPED)
    assert isinstance(s.task, perception.PerceptionTask)
    c = s.task.camera
    assert c.width == 640 and c.height == 480 and c.fps == 30
    assert "RRT-Connect" in perception.describe(s)
    assert len(s.task.obstacles) == 6


@pytest.mark.parametrize("old, new, match", [
    ("record: true", "record: true\nbogus: 1", r"line \d+: .*bogus"),
    ("    voxel_size: 0.03", "    voxel_size: 0.5", r"voxel_size 0.5 m is outside"),
    ("  obstacles: [chair,", "  obstacles: [sofa,", r"obstacles names 'sofa', which no directive adds"),
    ("    depth: true", "    depth: false", r"camera.depth must be true"),
    ("    start_xy: [-0.77, -0.45]", "    start_xy: [-0.77]", r"planner.start_xy must be \[x, y\]"),
    ("    sigma_far: 0.04", "    sigma_far: -1", r"noise.sigma_far must be a finite number >= 0"),
])
def test_bad_files_name_the_field(tmp_path, old, new, match):
    assert old in TEXT, old
    path = tmp_path / "bad.yaml"
    path.write_text(TEXT.replace(old, new))
    with pytest.raises(ConfigError, match=match):
        load_scenario(path)


def test_a_start_inside_an_obstacle_fails_the_run_with_a_reason(tmp_path):
    path = tmp_path / "blocked.yaml"
    path.write_text(TEXT.replace("    start_xy: [-0.77, -0.45]", "    start_xy: [-0.15, -0.05]")
                    .replace("simulation_duration: 0.2", "simulation_duration: 0.0"))
    summary = run_scenario(load_scenario(path), "blocked", tmp_path / "out", record=False)
    assert not summary["success"]
    assert "start (-0.150, -0.050) lies inside obstacle obstacle_1" in summary["failure"]


def test_run_writes_everything_and_meets_the_targets(tmp_path):
    out = tmp_path / "perception"
    assert cli.main(["run", str(SHIPPED), "--out", str(out), "--duration", "0.1"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["frames"] == 4
    assert m["obstacles_found"] == m["obstacles_true"] == 6 and m["phantoms"] == 0
    assert m["floor_normal_error_deg"] < 1 and m["floor_offset_error_m"] < 0.01
    assert m["box_center_error_max_m"] < 0.03 and m["box_size_error_max_m"] < 0.05
    assert m["path_clearance_min_m"] >= 0.0965 + 0.05 - 1e-3
    assert m["path_clearance_true_min_m"] >= 0.0965
    assert m["walk_steps"] > 0 and m["path_length_m"] > 2.0
    for key in ("frame_ms", "plan_ms", "frame_ms_stages", "rrt_ms"):
        assert key in m
    for name in ("segmentation", "top_view", "depth_noise", "frame_times"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 10_000
    html = (out / "recording.html").read_text()
    assert "perception/cloud" in html or len(html) > 100_000
    env = load_environment(out / "environment.xml")
    assert len(env.obstacles) == 6
    assert len(load_environment(out / "environment.json").obstacles) == 6
    logs = np.load(out / "logs.npz")
    assert logs["depth_noisy"].shape == (480, 640) and logs["com_path"].shape[1] == 2
    assert logs["stage_ms"].shape == (4, len(logs["stage_names"]))
    # The plan-path command reads the environment file back.
    parser = argparse.ArgumentParser()
    commands.add_subcommands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["plan-path", str(out / "environment.xml"), "--start", "-0.77",
                              "-0.45", "--goal", "1.2", "0.43", "--out", str(out / "path.json")])
    assert args.func(args) == 0
    path = json.loads((out / "path.json").read_text())
    assert np.allclose(path["path"][0], [-0.77, -0.45]) and path["clearance_min_m"] > 0.14
    args = parser.parse_args(["plan-path", str(out / "environment.xml"), "--start", "-0.15",
                              "-0.05", "--goal", "1.2", "0.43"])
    with pytest.raises(PlanningError, match="inside obstacle"):
        args.func(args)
    bad = tmp_path / "bad.xml"
    bad.write_text("<environment version='1'>")
    args = parser.parse_args(["plan-path", str(bad), "--start", "0", "0", "--goal", "1", "1"])
    with pytest.raises(DataError, match="bad.xml, line 1: not well-formed"):
        args.func(args)


def test_the_cli_reports_a_bad_perception_file_on_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(TEXT.replace("    voxel_size: 0.03", "    voxel_size: -1"))
    assert cli.main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hoap-drake: error:") and "voxel_size" in err and "\n" not in err
