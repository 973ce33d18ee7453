"""Benchmarks of the decision module (thesis 6.5 / 7.3) for ``hoap-drake bench``.

- ``orders``: per order of `ORDERS`, the cost of `parse_order` (the lark LALR parse and the goals)
  and of `plan_order` (parse + Dijkstra on the posture graph + the skills' arguments) in the
  shipped perception scene's world (`scene_world`, built once, outside the timing); medians of
  ``repeats`` rounds of `CALLS` calls each. The ratio is plan over parse in the same round.
"""

from __future__ import annotations

import statistics
import time

__all__ = ["ORDERS", "CALLS", "bench_orders", "run_benchmarks", "table_rows"]

#: The orders timed: each kind of order the README lists, a long polite one, a refusal.
ORDERS = (
    "stand up, walk to the door and open it",
    "open the door",
    "walk to the door",
    "stand up",
    "could you please get up, then head to the door and after that open it, thank you",
    "open the window",
)
#: Calls per order per round.
CALLS = 200


def _per_call_us(fn, text: str, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn(text)
    return 1e6 * (time.perf_counter() - t0) / calls


def bench_orders(world=None, *, calls: int = CALLS) -> dict:
    """``{order: {"parse_us", "plan_us", "skills" or "refused"}}`` for one round."""
    from hoap_drake.errors import OrderError
    from hoap_drake.planning.orders import parse_order
    from hoap_drake.planning.skills import plan_order

    if world is None:
        world = _scene_world()
    parse_order(ORDERS[0])  # builds the parser (cached) outside the timing

    def plan(text):
        try:
            return plan_order(text, world)
        except OrderError as e:
            return e

    out = {}
    for text in ORDERS:
        result = plan(text)
        out[text] = {"parse_us": _per_call_us(parse_order, text, calls),
                     "plan_us": _per_call_us(plan, text, calls)}
        if isinstance(result, OrderError):
            out[text]["refused"] = str(result)
        else:
            out[text]["skills"] = list(result.names())
    return out


def _scene_world():
    from hoap_drake.scenarios.config import SIMS_DIR, load_scenario
    from hoap_drake.scenarios.order_world import scene_world

    return scene_world(load_scenario(SIMS_DIR / "perception.yaml"), name="perception")


def run_benchmarks(repeats: int = 3) -> dict:
    """The figures of the module docstring."""
    world = _scene_world()
    rounds = [bench_orders(world) for _ in range(repeats)]
    out = {}
    for text in ORDERS:
        parse = [r[text]["parse_us"] for r in rounds]
        plan = [r[text]["plan_us"] for r in rounds]
        out[text] = {**{k: v for k, v in rounds[-1][text].items() if k in ("skills", "refused")},
                     "parse_us": float(statistics.median(parse)),
                     "plan_us": float(statistics.median(plan)),
                     "plan_over_parse": float(statistics.median(
                         p / q for p, q in zip(plan, parse)))}
    return {"orders": out, "calls": CALLS}


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """``(name, median with unit, ratio or "")`` rows for the README table."""
    rows = []
    for text, r in results.get("orders", {}).items():
        what = "refused" if "refused" in r else f"{len(r['skills'])} skills"
        rows.append((f"order parse + plan: \"{text}\" ({what})", f"{r['plan_us']:.0f} us",
                     f"{r['plan_over_parse']:.2f}x parse alone ({r['parse_us']:.0f} us)"))
    return rows
