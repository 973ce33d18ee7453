"""Extra ``hoap-drake`` subcommands of the control package.

- ``hoap-drake fractional-approx ALPHA [--method all|oustaloup|fit|levy] [--w-lo] [--w-hi]
  [--order] [--dt] [--plot FILE]``: approximate ``s^ALPHA`` and print each method's errors
  against the exact operator over the band (continuous, and discretised at ``--dt``).
- ``hoap-drake fractional-seeds [SCENARIO] --seeds N [--first S] [--out FILE]``: repeat the
  experiment's tuning with N seeds and report how often each controller survives the overload
  (the thesis' verdict came from one DE run per controller).

``hoap-drake run fractional`` itself goes through the scenario kind
(``hoap_drake.control.experiment``).
"""

from __future__ import annotations

import math
from pathlib import Path

from hoap_drake.errors import ConfigError

__all__ = ["add_subcommands"]


def _cmd_approx(args) -> int:
    from hoap_drake.control import fractional as fr

    alpha = fr.check_order(args.alpha)
    lo, hi = fr.check_band(args.w_lo, args.w_hi)
    if not args.dt > 0:
        raise ConfigError(f"--dt {args.dt}: the sample period must be positive, s")
    methods = ["oustaloup", "fit", "levy"] if args.method == "all" else [args.method]
    rows = []
    curves = {}
    for method in methods:
        if method == "levy":
            zpk, info = fr.levy_fit(alpha, lo, hi, args.order)
            note = (f"cond {info['condition']:.1e}, "
                    f"{'stable' if info['stable'] else 'UNSTABLE'}")
        elif method == "oustaloup":
            zpk = fr.oustaloup(alpha, lo / 10 ** fr.OUSTALOUP_MARGIN_DECADES,
                               hi * 10 ** fr.OUSTALOUP_MARGIN_DECADES, args.order)
            note = f"band widened {fr.OUSTALOUP_MARGIN_DECADES:g} decade each side"
        else:
            zpk = fr.fit_frequency_response(alpha, lo, hi, args.order)
            note = "log least squares"
        cont = fr.approximation_error(zpk, alpha, lo, hi)
        disc_txt = "-"
        if method != "levy" or info["stable"]:
            disc = fr.zpk_to_cascade(fr.tustin(zpk, args.dt))
            d = fr.approximation_error(lambda w: fr.discrete_frequency_response(disc, w), alpha,
                                       lo, min(hi, 0.9 * math.pi / args.dt))
            disc_txt = f"{d.max_magnitude_db:7.3f} dB {d.max_phase_deg:7.2f} deg"
        rows.append((method, cont, disc_txt, note))
        curves[method] = zpk
    print(f"s^{alpha:g} on [{lo:g}, {hi:g}] rad/s, order {args.order}; ideal slope "
          f"{20 * alpha:g} dB/decade, phase {90 * alpha:g} deg")
    print(f"{'method':10s} {'|mag err|':>10s} {'|phase err|':>12s} {'slope':>8s} {'phase':>8s}"
          f"  discrete (dt {args.dt:g} s)      note")
    for method, e, disc_txt, note in rows:
        print(f"{method:10s} {e.max_magnitude_db:8.3f} dB {e.max_phase_deg:8.2f} deg "
              f"{e.slope_db_per_decade:8.2f} {e.mean_phase_deg:8.2f}  {disc_txt:28s} {note}")
    if args.plot:
        from hoap_drake.control.figures import plot_approximations

        plot_approximations(alpha, curves, lo, hi, Path(args.plot))
        print(f"wrote {args.plot}")
    return 0


def _cmd_seeds(args) -> int:
    from hoap_drake.control.seed_study import seed_study
    from hoap_drake.io import write_json_atomic
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.fractional import FractionalTask

    if args.seeds < 1:
        raise ConfigError(f"--seeds {args.seeds}: give at least one seed")
    _, path = resolve_scenario(args.scenario)
    scenario = load_scenario(path)
    if not isinstance(scenario.task, FractionalTask):
        raise ConfigError(f"{path}: fractional-seeds needs a scenario with task: "
                          f"!FractionalTask, not !{type(scenario.task).__name__}")
    config = scenario.task
    seeds = list(range(args.first, args.first + args.seeds))
    study = seed_study(config, seeds, quiet=args.quiet)
    for kind, s in study["summary"].items():
        print(f"{kind:6s}: regions with mass margin >= load {s['regions_with_margin_at_least_load']}"
              f"/{s['regions']}, median margin {s['median_mass_margin_kg']:.2f} kg, overloaded "
              f"runs stable {s.get('overloaded_runs_stable', '-')}/{s.get('runs', '-')}")
    write_json_atomic(Path(args.out), study)
    print(f"wrote {args.out}")
    return 0


def add_subcommands(subparsers) -> None:
    """Add the control package's subcommands to the ``hoap-drake`` parser."""
    approx = subparsers.add_parser(
        "fractional-approx", help="rational approximations of s^alpha and their errors")
    approx.add_argument("alpha", type=float, help="order, 0 < |alpha| < 1")
    approx.add_argument("--method", choices=["all", "oustaloup", "fit", "levy"], default="all",
                        help="the approximation: Oustaloup's recursive poles and zeros, a "
                             "least-squares frequency fit, Levy's method, or all (default)")
    approx.add_argument("--w-lo", type=float, default=0.1, help="band start, rad/s")
    approx.add_argument("--w-hi", type=float, default=1000.0, help="band end, rad/s")
    approx.add_argument("--order", type=int, default=8, help="zero/pole pairs")
    approx.add_argument("--dt", type=float, default=1e-3, help="Tustin sample period, s")
    approx.add_argument("--plot", help="write a Bode plot to this file")
    approx.set_defaults(func=_cmd_approx)

    seeds = subparsers.add_parser(
        "fractional-seeds", help="repeat the fractional experiment's tuning over DE seeds")
    seeds.add_argument("scenario", nargs="?", default="fractional",
                       help="a scenario with task: !FractionalTask (default: fractional)")
    seeds.add_argument("--seeds", type=int, default=4,
                       help="how many DE seeds to tune with (default 4)")
    seeds.add_argument("--first", type=int, default=0, help="the first seed (default 0)")
    seeds.add_argument("--out", default="out/fractional_seeds.json",
                       help="the JSON file to write (default out/fractional_seeds.json)")
    seeds.add_argument("--quiet", action="store_true", help="no progress output")
    seeds.set_defaults(func=_cmd_seeds)

