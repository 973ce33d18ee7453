"""`hoap-drake bench`: every chapter's speed figures in one run, as medians and ratios.

One module per chapter, each with ``run_benchmarks(repeats) -> dict`` and ``table_rows(results)
-> [(name, value, ratio)]``; what each measures, and against what, is in its docstring:
`robot` (standing against the bare plant, ch. 2), `walking` (the walk against the bare plant
replaying it, preview plan against `ZmpPlanner`, MPC, IK; ch. 2), `standup` (ch. 3), `door`
(ch. 4), `control` (ch. 5), `perception` (ch. 6), `orders` (the decision module, 6.5 /
7.3), `parallel` (the executor), `dance` (retargeting and the dance, 2.4), `whole_task`,
`fractional_full` (ch. 5's controllers on the full robot, issue 16). `run_benchmarks`
runs them in that order;
`print_table` prints their rows. The machine is noisy (2 cores): every figure is a median of
``repeats`` runs, and every ratio is between runs of the same round.
"""

from __future__ import annotations

import importlib

__all__ = ["CHAPTER_BENCHMARKS", "run_benchmarks", "table_rows", "print_table"]

#: The chapter modules, in table order.
CHAPTER_BENCHMARKS = ("hoap_drake.bench.robot", "hoap_drake.bench.walking",
                      "hoap_drake.bench.standup", "hoap_drake.bench.door",
                      "hoap_drake.bench.control", "hoap_drake.bench.perception",
                      "hoap_drake.bench.orders", "hoap_drake.bench.parallel",
                      "hoap_drake.bench.dance", "hoap_drake.bench.whole_task",
                      "hoap_drake.bench.fractional_full")


def run_benchmarks(repeats: int = 3, quiet: bool = True, modules=CHAPTER_BENCHMARKS) -> dict:
    """Runs each chapter module's benchmarks with `repeats`; returns their results by module."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    chapters = {}
    for module in modules:
        if not quiet:
            print(f"bench: {module}", flush=True)
        chapters[module] = importlib.import_module(module).run_benchmarks(repeats)
    return {"repeats": repeats, "chapters": chapters}


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """Every chapter's (name, median with unit, ratio or "") rows, in the results' order."""
    rows = []
    for module, chapter in results["chapters"].items():
        rows += [tuple(row) for row in importlib.import_module(module).table_rows(chapter)]
    return rows


def print_table(results: dict) -> None:
    """The rows of `table_rows` as a fixed-width table."""
    rows = table_rows(results)
    width = max([48] + [len(name) for name, _, _ in rows])
    value_width = max([10] + [len(value) for _, value, _ in rows])
    print(f"median of {results['repeats']} runs")
    print(f"{'benchmark':{width}s} {'median':>{value_width}s}  ratio")
    for name, value, ratio in rows:
        print(f"{name:{width}s} {value:>{value_width}s}  {ratio}".rstrip())
