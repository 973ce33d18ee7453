"""``hoap-drake bench``: every benchmark (`hoap_drake.bench`), a table, and a JSON file."""

from __future__ import annotations

from pathlib import Path


def _cmd_bench(args) -> int:
    from hoap_drake.bench import print_table, run_benchmarks
    from hoap_drake.io import write_json_atomic

    results = run_benchmarks(repeats=args.repeats, quiet=args.quiet)
    print_table(results)
    write_json_atomic(Path(args.out), results)
    print(f"wrote {args.out}")
    return 0


def add_subcommands(sub) -> None:
    bench = sub.add_parser("bench", help="run the benchmarks, print a table, write JSON")
    bench.add_argument("--out", default="out/bench.json", help="the JSON file to write")
    bench.add_argument("--repeats", type=int, default=3,
                       help="timed runs per benchmark (the table shows medians)")
    bench.add_argument("--quiet", action="store_true", help="no progress output")
    bench.set_defaults(func=_cmd_bench)
