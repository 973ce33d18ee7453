"""The control package's benchmarks and CLI subcommands."""

import argparse

import pytest

from hoap_drake.control import bench, commands
from hoap_drake.errors import ModelError


def _parser():
    parser = argparse.ArgumentParser(prog="hoap-drake")
    commands.add_subcommands(parser.add_subparsers(dest="command", required=True))
    return parser


def test_fractional_approx_prints_every_method(capsys, tmp_path):
    plot = tmp_path / "bode.png"
    args = _parser().parse_args(["fractional-approx", "0.5", "--plot", str(plot)])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    for method in ("oustaloup", "fit", "levy"):
        assert method in out
    assert "UNSTABLE" in out  # Levy's fit at order 8 over 4 decades
    assert plot.stat().st_size > 0


@pytest.mark.parametrize("argv, message", [
    (["fractional-approx", "1.5"], "supported range"),
    (["fractional-approx", "0.5", "--w-lo", "10", "--w-hi", "1"], "w_lo < w_hi"),
    (["fractional-approx", "0.5", "--order", "0"], "order"),
])
def test_fractional_approx_bad_input(argv, message):
    args = _parser().parse_args(argv)
    with pytest.raises(ModelError, match=message):
        args.func(args)


def test_controller_step_cost_and_table_rows():
    assert bench.controller_step_cost("linear", steps=200) > 0
    fake = {"fopid_step_linear_system_us": 3.2, "fopid_step_python_leaf_us": 12.3,
            "fopid_python_over_linear": 3.8, "scheduled_step_us": 13.6,
            "de_generation_vectorised_s": 0.3, "de_generation_one_by_one_s": 9.0,
            "de_vectorised_speedup": 30.0, "de_region_tuning_10_generations_s": 2.5,
            "sweep_s_per_run_serial": 1.4,
            "sweep_s_per_run_pool2": 0.8, "sweep_pool2_speedup": 1.75, "repeats": 1}
    rows = bench.table_rows(fake)
    assert len(rows) == 6
    assert all(isinstance(c, str) for row in rows for c in row)
    assert rows[0][1] == "3.20 us"


@pytest.mark.slow
def test_run_benchmarks():
    results = bench.run_benchmarks(repeats=1)
    assert results["fopid_step_linear_system_us"] > 0
    assert len(bench.table_rows(results)) == 6
