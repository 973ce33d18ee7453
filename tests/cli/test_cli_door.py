"""`hoap-drake door demos|learn` end to end through the CLI entry point (reduced synthetic set)."""

import json
import math

import numpy as np
import pytest

from hoap_drake.cli import main
from hoap_drake.learning.door.plan import BEHAVIOURS, load_door_plan


@pytest.fixture(scope="module")
def learn_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("door_learn")
    code = main(["door", "learn", "--out", str(out), "--participants", "3", "--trials", "3",
                 "--quiet"])
    assert code == 0
    return out


def test_door_learn_writes_every_output(learn_out):
    out = learn_out
    for name in ("summary.json", "plan_imitation.json", "plan_innovation.json",
                 "selector.json", "plots/fig_4_7.png", "plots/fig_4_8.png", "plots/fig_4_9.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["demonstrations"]["trials"] >= 8 and s["demonstrations"]["participants"] == 3
    assert set(s["gmm_components"]["bm"]) == set(BEHAVIOURS)
    assert set(s["gmm_components"]["bic"]) == set(BEHAVIOURS)
    assert 0.5 < s["selector_agreement"] <= 1.0
    im, inn = np.array(s["reward_means"]["imitation"]), np.array(s["reward_means"]["innovation"])
    assert im.shape == inn.shape == (len(s["episodes"]),)
    assert s["innovation_episodes_at_least_imitation"] and np.all(inn >= im - 1e-9)
    assert inn.sum() > im.sum()
    assert s["J"] >= 0 and s["J_prime"] > 0
    assert s["door_angle_deg"]["innovation"] >= s["door_angle_deg"]["pass"] - 1e-6
    assert 48 < s["door_angle_deg"]["pass"] < 50
    for which in ("imitation", "innovation"):
        plan = load_door_plan(out / f"plan_{which}.json")
        assert plan.source == which
        assert math.degrees(plan.door_angle) == pytest.approx(s["door_angle_deg"][which])
    sel = json.loads((out / "selector.json").read_text())
    assert sel  # the robot-scaled SelectorMatrix.to_dict


def test_bad_input_prints_one_line_and_fails(tmp_path, capsys):
    code = main(["door", "learn", str(tmp_path / "missing"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("hoap-drake: error:")
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["door", "learn", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_door_demos_writes_the_synthetic_set(tmp_path, capsys):
    assert main(["door", "demos", "--out", str(tmp_path / "d"), "--seed", "1"]) == 0
    assert "synthetic" in capsys.readouterr().out
    assert any((tmp_path / "d").rglob("*.csv"))
