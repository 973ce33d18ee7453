"""Benchmark table formatting (the timed runs are `hoap-drake bench`)."""

import pytest

from hoap_drake.bench.standup import run_benchmarks, table_rows


def test_table_rows_format():
    rows = table_rows({
        "standup_imitation_innovation": {"median_s": 8.04, "goal_s": 10.0},
        "standup_fitness": {"population": 24, "vectorised_median_s": 0.12,
                            "loop_median_s": 2.4, "ratio": 20.0},
        "identification": {"median_s": 3.2},
    })
    assert rows[0][1] == "8.0 s" and rows[1][2].startswith("20.0x") and rows[2][1] == "3.2 s"
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    assert table_rows({"identification": {"skipped": "no data"}})[0][1] == "skipped"


@pytest.mark.slow
def test_run_benchmarks_once():
    res = run_benchmarks(1)
    assert res["standup_fitness"]["ratio"] > 1


def test_template_uses_no_temporary_folder_and_equals_the_files(tmp_path, monkeypatch):
    import tempfile

    import numpy as np

    from hoap_drake.bench import standup as bench
    from hoap_drake.learning.demos.demonstrations import load_demonstrations
    from hoap_drake.learning.demos.synthetic_standup import (
        TABLE_3_2,
        SyntheticConfig,
        write_synthetic_demonstrations,
    )
    from hoap_drake.learning.standup.template import human_template

    write_synthetic_demonstrations(tmp_path, SyntheticConfig(participants=TABLE_3_2[:2],
                                                             trials_per_participant=5, seed=0))
    from_files = human_template(load_demonstrations(tmp_path))

    def refuse(*args, **kwargs):
        raise AssertionError("a temporary file or folder was made")

    for name in ("mkdtemp", "mkstemp", "TemporaryDirectory"):
        monkeypatch.setattr(tempfile, name, refuse)
    template = bench._template()
    for key in ("t", "T_poly", "T_gauss"):
        assert np.array_equal(getattr(template, key), getattr(from_files, key))
    assert all(np.array_equal(a.r, b.r) for a, b in zip(template.poly, from_files.poly))
