"""``hoap-drake bench``: every benchmark (`hoap_drake.bench`), a table, and a JSON file."""

from __future__ import annotations

from pathlib import Path


def _cmd_bench(args) -> int:
    from hoap_drake.bench import print_table, run_benchmarks
    from hoap_drake.io import write_json_atomic

    from hoap_drake.bench import CHAPTER_BENCHMARKS
    from hoap_drake.errors import ConfigError

    # A chapter by its module's name (`hoap-drake bench push`); none: every chapter of the
    # table (push, minutes of bisected walks, only when named).
    known = {m.rsplit(".", 1)[1]: m for m in CHAPTER_BENCHMARKS + ("hoap_drake.bench.push",)}
    unknown = [c for c in args.chapters if c not in known]
    if unknown:
        raise ConfigError(f"bench: unknown chapter {unknown[0]!r}; one of {', '.join(known)}")
    modules = tuple(known[c] for c in args.chapters) or CHAPTER_BENCHMARKS
    results = run_benchmarks(repeats=args.repeats, quiet=args.quiet, modules=modules)
    print_table(results)
    write_json_atomic(Path(args.out), results)
    print(f"wrote {args.out}")
    return 0


def add_subcommands(sub) -> None:
    bench = sub.add_parser("bench", help="run the benchmarks, print a table, write JSON")
    bench.add_argument("chapters", nargs="*", metavar="CHAPTER",
                       help="only these chapters (robot, walking, ..., push); default: all "
                            "but push")
    bench.add_argument("--out", default="out/bench.json", help="the JSON file to write")
    bench.add_argument("--repeats", type=int, default=3,
                       help="timed runs per benchmark (the table shows medians)")
    bench.add_argument("--quiet", action="store_true", help="no progress output")
    bench.set_defaults(func=_cmd_bench)
