"""Resumable learning (issue 15): the stand-up learning and the door learning stopped part-way
(an interruption inside a DE generation, or between two DE runs) and run again with the same
checkpoint folder end with exactly the uninterrupted learning's answer; the CLI's --resume is
checked before any work."""

import dataclasses

import numpy as np
import pytest

from hoap_drake.cli import main
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.learn import learn_door, learn_from_trajectories
from hoap_drake.learning.door.rewards import DoorGeometry
from hoap_drake.learning.standup.problems import StandupEvaluator
from hoap_drake.learning.standup.standup import LearnConfig, learn_standup


class Stop(Exception):
    """Stands for an interruption (Ctrl-C, a killed job)."""


STANDUP = LearnConfig(seed=3, imitation_de=(6, 3), innovation_de=(6, 3), refine=False,
                      variants=False, hypothesis_runs=1, hypothesis_de=(6, 2))


@pytest.fixture(scope="module")
def template():
    from hoap_drake.bench.standup import _template

    return _template()


def _same_solution(a, b):
    np.testing.assert_array_equal(a.q_via, b.q_via)
    assert (a.cost, a.de_generations, a.de_evaluations) == \
        (b.cost, b.de_generations, b.de_evaluations)


@pytest.mark.parametrize("stop_at", [4, 9])
def test_standup_learning_resumes_to_the_uninterrupted_result(template, tmp_path, monkeypatch,
                                                              stop_at):
    reference = learn_standup(template, STANDUP)
    real = StandupEvaluator._evaluate
    calls = [0]

    def interrupted(self, Q):
        calls[0] += 1
        if calls[0] == stop_at:   # a population's simulation, in the middle of a DE run
            raise Stop
        return real(self, Q)

    monkeypatch.setattr(StandupEvaluator, "_evaluate", interrupted)
    with pytest.raises(Stop):
        learn_standup(template, STANDUP, checkpoint=tmp_path)
    monkeypatch.setattr(StandupEvaluator, "_evaluate", real)
    resumed = learn_standup(template, STANDUP, checkpoint=tmp_path)
    _same_solution(reference.imitation, resumed.imitation)
    _same_solution(reference.innovation, resumed.innovation)
    assert len(resumed.hypothesis.profiles) == 1
    np.testing.assert_array_equal(reference.hypothesis.profiles[0],
                                  resumed.hypothesis.profiles[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hypothesis-01", "imitation",
                                                          "innovation"]


DOOR = dataclasses.replace(DoorLearnConfig(), demo_participants=2, demo_trials=3,
                           gmm_max_components=2, de_population=6, de_generations=2,
                           global_population=6, global_generations=2, seed=1)


@pytest.fixture(scope="module")
def door_humans():
    """The synthetic humans' trajectories and GMR paths (the slow part, done once)."""
    base = learn_door(None, DOOR)
    refs = {b: np.asarray(v) for b, v in base.info["human_references"].items()}
    return base.trajectories, refs, DoorGeometry(**base.info["human_door"])


def test_door_learning_resumes_to_the_uninterrupted_result(door_humans, tmp_path, monkeypatch):
    from hoap_drake.learning.door import search

    trajectories, refs, human_door = door_humans

    def learn(**kw):
        return learn_from_trajectories(trajectories, refs, DOOR, human_door=human_door, **kw)

    reference = learn()
    real = search.solve_de
    calls = [0]

    def interrupted(prog, options):
        calls[0] += 1
        if calls[0] == 7:   # between two episodes' DE runs
            raise Stop
        return real(prog, options)

    monkeypatch.setattr(search, "solve_de", interrupted)
    with pytest.raises(Stop):
        learn(checkpoint=tmp_path)
    assert len(list(tmp_path.iterdir())) == 6
    monkeypatch.setattr(search, "solve_de", real)
    resumed = learn(checkpoint=tmp_path)
    np.testing.assert_array_equal(reference.imitation_profile, resumed.imitation_profile)
    np.testing.assert_array_equal(reference.innovation_profile, resumed.innovation_profile)
    assert (reference.J, reference.J_prime) == (resumed.J, resumed.J_prime)


def test_a_resume_folder_that_is_a_file_is_one_line_before_any_work(tmp_path, capsys):
    bad = tmp_path / "state"
    bad.write_text("a file")
    for argv in (["standup", "learn", "--out", str(tmp_path / "o"), "--resume", str(bad)],
                 ["identify", "--out", str(tmp_path / "o"), "--resume", str(bad)],
                 ["door", "learn", "--out", str(tmp_path / "o"), "--resume", str(bad)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--resume" in err and "not a folder" in err, err
    assert not (tmp_path / "o").exists()
