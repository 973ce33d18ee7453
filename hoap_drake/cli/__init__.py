"""The `hoap-drake` command line: one module per command group.

    hoap-drake run [NAME|PATH] [--out DIR] [--seed N] [--duration S] [--set FIELD=VALUE]...
    hoap-drake list | diagram NAME | bench | dynamics | model
    hoap-drake standup ... | door ... | identify ... | fractional-approx ... | plan-path ...

Errors print one line (`hoap-drake: error: ...`) and exit with status 2; `--debug` shows the
traceback instead. A run that completes but whose robot falls exits with status 1.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from hoap_drake.errors import HoapDrakeError

#: The command groups, each with ``add_subcommands(subparsers)``.
COMMAND_MODULES = ("hoap_drake.cli.scenarios", "hoap_drake.cli.standup", "hoap_drake.cli.door",
                   "hoap_drake.cli.control", "hoap_drake.cli.perception",
                   "hoap_drake.cli.robot", "hoap_drake.cli.bench")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoap-drake", description=__doc__.split("\n")[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        importlib.import_module(module).add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not args.debug:
        # Drake's own INFO lines (the Meshcat URL) are noise in a headless run.
        import pydrake.common  # noqa: F401  (sets the "drake" logger up; then quieten it)

        logging.getLogger("drake").setLevel(logging.WARNING)
    try:
        return args.func(args)
    except HoapDrakeError as e:
        if args.debug:
            raise
        print(f"hoap-drake: error: {e}", file=sys.stderr)
        return 2
    except (RuntimeError, ValueError, SystemExit) as e:
        # Drake reports some failures as RuntimeError or, through its assertion handler,
        # SystemExit: report them on one line too, with how to see more.
        if args.debug or (isinstance(e, SystemExit) and e.code in (0, None)):
            raise
        message = " ".join(str(e).split()) or type(e).__name__
        print(f"hoap-drake: error: {type(e).__name__}: {message} (rerun with --debug for the "
              "traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
