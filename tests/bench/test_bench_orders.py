"""The decision module's benchmark: one short round, and its table rows."""

from hoap_drake.bench.orders import ORDERS, bench_orders, table_rows


def test_one_round_times_every_order_and_plans_or_refuses_it():
    res = bench_orders(calls=3)
    assert list(res) == list(ORDERS)
    assert res[ORDERS[0]]["skills"] == ["stand_up", "walk_to(door)", "open_door"]
    assert res["open the window"]["refused"].startswith("cannot open the window")
    assert all(r["parse_us"] > 0 and r["plan_us"] > 0 for r in res.values())


def test_table_rows_format():
    rows = table_rows({"orders": {
        "stand up": {"skills": ["stand_up"], "parse_us": 400.0, "plan_us": 500.0,
                     "plan_over_parse": 1.25},
        "sit down": {"refused": "cannot sit down: no skill for it", "parse_us": 300.0,
                     "plan_us": 330.0, "plan_over_parse": 1.1}}})
    assert rows[0] == ('order parse + plan: "stand up" (1 skills)', "500 us",
                       "1.25x parse alone (400 us)")
    assert rows[1][0].endswith("(refused)")
