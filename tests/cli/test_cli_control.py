"""`hoap-drake fractional-approx` (the control command group, `hoap_drake.cli.control`)."""

import argparse

import pytest

from hoap_drake.cli import control
from hoap_drake.errors import ModelError


def _parser():
    parser = argparse.ArgumentParser(prog="hoap-drake")
    control.add_subcommands(parser.add_subparsers(dest="command", required=True))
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
