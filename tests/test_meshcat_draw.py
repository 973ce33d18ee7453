"""hoap_drake.meshcat_draw: the drawn objects exist at their Meshcat paths, and a footprint's
corners are its rectangle's (area, centre, heading)."""

import math

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from hoap_drake.meshcat_draw import (
    draw_box,
    draw_footsteps,
    draw_marker,
    draw_polyline,
    footprint_corners,
    pose_xyz_rpy,
)


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat(MeshcatParams(host="localhost", port=0))


def _shoelace(P):
    x, y = P[:, 0], P[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def test_footprint_corners_are_the_rotated_rectangle():
    C = footprint_corners(0.3, -0.1, math.radians(30), 0.108, 0.073, centre_ahead=0.014)
    assert _shoelace(C) == pytest.approx(0.108 * 0.073)  # counter-clockwise, the sole's area
    heading = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    np.testing.assert_allclose(C.mean(axis=0), [0.3, -0.1] + 0.014 * heading, atol=1e-12)
    # The front edge (corners 0 and 3) is perpendicular to the heading, 54 mm ahead of centre.
    np.testing.assert_allclose((C[0] - C[3]) @ heading, 0.0, atol=1e-12)
    assert (C[0] - C.mean(axis=0)) @ heading == pytest.approx(0.054)


def test_objects_are_drawn_at_their_paths(meshcat):
    draw_box(meshcat, "test/boxes/b0", (0.2, 0.3, 0.0), pose_xyz_rpy((1, 0, 0.1)))
    draw_polyline(meshcat, "test/path", [[0, 0], [1, 0], [1, 1]])
    draw_footsteps(meshcat, "test/steps", [[0, -0.04, 0], [0.05, 0.04, 0]], length=0.1,
                   width=0.07, sides=["R", "L"])
    draw_marker(meshcat, "test/goal", (1.0, 1.0))
    for path in ("test/boxes/b0", "test/path", "test/steps/right", "test/steps/left",
                 "test/goal"):
        assert meshcat.HasPath(path), path
    assert not meshcat.HasPath("test/steps/steps")


def test_bad_shapes_are_refused(meshcat):
    with pytest.raises(ValueError, match="points must be"):
        draw_polyline(meshcat, "test/bad", np.zeros((3, 4)))
    with pytest.raises(ValueError, match="finite"):
        draw_polyline(meshcat, "test/bad", [[0, 0], [np.nan, 1]])
    with pytest.raises(ValueError, match="2 sides for 1 steps"):
        draw_footsteps(meshcat, "test/bad", [[0, 0, 0]], length=0.1, width=0.1,
                       sides=["R", "L"])
