"""Perceived against true: the rendered room with the depth noise on, on several layouts
(issue 6: floor normal within 1 degree and offset within 1 cm; every obstacle taller than 5 cm
found; box centres within 3 cm and sizes within 5 cm; no phantoms)."""

import math

import pytest

from hoap_drake.perception.ground_truth import compare_boxes, floor_errors

NAMES = ["shipped", "walls", "close", "far"]


def test_every_layout_is_tested(layout_names):
    assert sorted(NAMES) == sorted(layout_names)


@pytest.mark.parametrize("layout", NAMES)
def test_layout_meets_the_targets(layout, perceive_layout):
    results, truth, s = perceive_layout(layout)
    tall = [t.id for t in truth if t.size[2] > 0.05]
    assert tall, "a layout needs obstacles"
    for k, result in enumerate(results):
        env = result.environment
        normal_err, offset_err = floor_errors(env, true_height=0.0)
        assert math.degrees(normal_err) < 1.0, (layout, k)
        assert offset_err < 0.01, (layout, k)
        acc = compare_boxes(env.obstacles, truth)
        assert not acc.phantoms, (layout, k, acc.phantoms)
        assert not [m for m in acc.missed if m in tall], (layout, k, acc.missed)
        for true_id, perceived_id, centre, size, _ in acc.matches:
            assert centre < 0.03, (layout, k, true_id, centre)
            assert size < 0.05, (layout, k, true_id, size)
        assert result.stats["floor_fraction"] > 0.5


def test_obstacles_against_walls_keep_their_size(perceive_layout):
    """Wall points go by their normals, so an obstacle touching a wall keeps its extent up to
    the crop's 2 cm margin."""
    results, truth, _ = perceive_layout("walls")
    acc = compare_boxes(results[-1].environment.obstacles, truth)
    matched = {m[0]: m for m in acc.matches}
    for name in ("box_medium", "box_large", "bucket", "box_small"):
        assert matched[name][3] < 0.04


def test_close_obstacles_stay_apart(perceive_layout):
    results, truth, _ = perceive_layout("close")
    acc = compare_boxes(results[-1].environment.obstacles, truth)
    assert {"box_medium", "box_small"} <= {m[0] for m in acc.matches}
    assert len(results[-1].environment.obstacles) == len(truth)


def test_frames_differ_only_by_noise(perceive_layout):
    results, _, _ = perceive_layout("shipped")
    counts = {len(r.environment.obstacles) for r in results}
    assert counts == {6}
    assert results[0].points.shape != results[1].points.shape or \
        (results[0].points != results[1].points).any()
