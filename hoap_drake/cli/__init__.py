"""The `hoap-drake` command line: one module per command group.

    hoap-drake run [NAME|PATH] [--out DIR] [--seed N] [--duration S] [--set FIELD=VALUE]...
    hoap-drake list | diagram NAME | bench | dynamics | model | perceive FILE --out DIR
    hoap-drake standup ... | door ... | identify ... | fractional-approx ... | plan-path ...

Errors print one line (`hoap-drake: error: ...`) and exit with status 2; `--debug` (before or
after the command) shows the traceback instead. A run that completes but whose robot falls, or
whose task fails, exits with status 1; one cut short by ``--duration`` exits 0 unless the robot
fell (``truncated: true`` in its summary). Ctrl-C and SIGTERM print one line (`hoap-drake:
interrupted at t = 4.2 s; nothing written`) and exit with status 130 and 143.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import signal
import sys
import threading

from hoap_drake.errors import HoapDrakeError, Terminated

#: The command groups, each with ``add_subcommands(subparsers)``.
COMMAND_MODULES = ("hoap_drake.cli.scenarios", "hoap_drake.cli.standup", "hoap_drake.cli.door",
                   "hoap_drake.cli.control", "hoap_drake.cli.perception",
                   "hoap_drake.cli.robot", "hoap_drake.cli.bench", "hoap_drake.cli.sweep",
                   "hoap_drake.cli.orders")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoap-drake", description=__doc__.split("\n")[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        importlib.import_module(module).add_subcommands(sub)
    _global_options_everywhere(parser)
    return parser


def _global_options_everywhere(parser: argparse.ArgumentParser) -> None:
    """``--debug`` accepted after any (sub)command too, e.g. ``hoap-drake run walk --debug``
    (SUPPRESS as the default, so that a subcommand does not reset what was given before it)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                if not any("--debug" in a.option_strings for a in child._actions):
                    child.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                                       help="show tracebacks on errors (also before the "
                                            "command)")
                _global_options_everywhere(child)


def _setup_logging(debug: bool) -> None:
    logging.basicConfig(level=logging.INFO if debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    import pydrake.common  # noqa: F401  (sets the "drake" logger up)

    drake = logging.getLogger("drake")
    if not debug:
        # Drake's own INFO lines (the Meshcat URL) are noise in a headless run.
        drake.setLevel(logging.WARNING)


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def _sigterm_raises():
    """SIGTERM raises `Terminated` in the main thread while the command runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupted(args, status: int) -> int:
    action = next((v for k, v in vars(args).items() if k.endswith("_action") and v), None)
    where = f"while running `{args.command}{f' {action}' if action else ''}`"
    # `run` and the subcommands that set `staged` write through io.staged_dir.
    staged = args.command == "run" or getattr(args, "staged", False)
    runner = sys.modules.get("hoap_drake.scenarios.runner")
    if args.command == "run" and runner is not None:
        where = runner.PROGRESS.where()
    print(f"hoap-drake: interrupted {where}"
          + ("; nothing written" if staged else "; its outputs may be incomplete"),
          file=sys.stderr)
    return status


def _signal_status(e: BaseException) -> int | None:
    """130 / 143 if `e` is Ctrl-C / SIGTERM, or an ImportError an interruption caused (an
    extension module's initialisation interrupted raises "ImportError: initialization failed"
    from it); else None."""
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, KeyboardInterrupt):
            return 130
        if isinstance(e, Terminated):
            return 143
        e = e.__cause__ or e.__context__
    return None


def main(argv: list[str] | None = None) -> int:
    try:
        with _sigterm_raises():  # the imports take seconds: an interruption there is a line too
            parser = build_parser()
            args = parser.parse_args(argv)
            _setup_logging(args.debug)
    except (KeyboardInterrupt, Terminated, ImportError) as e:
        status = _signal_status(e)
        if status is None or "--debug" in (sys.argv[1:] if argv is None else argv):
            raise
        print("hoap-drake: interrupted while starting; nothing written", file=sys.stderr)
        return status
    try:
        with _sigterm_raises():
            return args.func(args)
    except (KeyboardInterrupt, Terminated, ImportError) as e:
        status = _signal_status(e)
        if status is None or args.debug:
            raise
        return _interrupted(args, status)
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
