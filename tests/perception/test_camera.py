"""The depth-noise model and system, the camera helpers and the projection to World."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.perception import DepthImageToPointCloud
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.common.value import AbstractValue
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, PixelType

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.perception.camera import (
    DepthNoise,
    DepthNoiseConfig,
    DepthProjector,
    add_depth_noise,
    camera_rotation_looking,
    depth_to_points,
    pixel_rays,
)

INFO = CameraInfo(64, 48, 58.0, 58.0, 31.5, 23.5)


def test_sigma_is_quadratic_through_the_two_points():
    c = DepthNoiseConfig()
    assert c.sigma(0.5) == pytest.approx(0.003)
    assert c.sigma(5.0) == pytest.approx(0.04)
    a, b = c.coefficients()
    assert c.sigma(3.0) == pytest.approx(a + 9 * b)


@pytest.mark.parametrize("z", [0.8, 2.0, 3.5])
def test_noise_statistics_match_the_model(z):
    c = DepthNoiseConfig(dropout=0.0)
    noisy = add_depth_noise(np.full((480, 640), z), c, np.random.default_rng(0))
    err = noisy - z
    assert abs(err.mean()) < 3 * c.sigma(z) / math.sqrt(err.size) + 1e-6
    assert err.std() == pytest.approx(c.sigma(z), rel=0.02)


def test_invalid_pixels_ranges_and_dropout():
    c = DepthNoiseConfig(dropout=0.1, max_range=4.0, min_range=0.6)
    d = np.full((100, 100), 2.0, dtype=np.float32)
    d[0, :10] = np.inf       # Drake's "too far"
    d[1, :10] = 0.0          # Drake's "too close"
    d[2, :10] = 4.5          # beyond the sensor's range
    d[3, :10] = 0.55         # nearer than its minimum
    out = add_depth_noise(d, c, np.random.default_rng(1))
    assert np.all(np.isinf(out[0, :10])) and np.all(out[1, :10] == 0)
    assert np.all(np.isinf(out[2, :10])) and np.all(out[3, :10] == 0)
    dropped = np.isinf(out[10:]).mean()
    assert dropped == pytest.approx(0.1, abs=0.01)


def test_bad_noise_config():
    with pytest.raises(ConfigError, match=r"noise: sigma_far \(0.001\) must be >= sigma_near"):
        DepthNoiseConfig(sigma_far=0.001).validate()
    with pytest.raises(ConfigError, match="dropout must be < 1"):
        DepthNoiseConfig(dropout=1.0).validate()


def _noise_output(system, t, depth):
    builder = DiagramBuilder()
    image = ImageDepth32F(INFO.width(), INFO.height())
    image.mutable_data[:, :, 0] = depth
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(image)))
    sys_ = builder.AddSystem(system)
    builder.Connect(src.get_output_port(), sys_.get_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    ctx.SetTime(t)
    return np.array(sys_.get_output_port().Eval(sys_.GetMyContextFromRoot(ctx)).data)[:, :, 0]


def test_noise_system_depends_only_on_seed_and_frame():
    depth = np.full((48, 64), 2.0)
    c = DepthNoiseConfig(dropout=0.0)
    a = _noise_output(DepthNoise(c, 64, 48, 30.0, seed=5), 0.1, depth)
    b = _noise_output(DepthNoise(c, 64, 48, 30.0, seed=5), 0.1 + 1e-6, depth)
    other_frame = _noise_output(DepthNoise(c, 64, 48, 30.0, seed=5), 0.2, depth)
    other_seed = _noise_output(DepthNoise(c, 64, 48, 30.0, seed=6), 0.1, depth)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, other_frame) and not np.array_equal(a, other_seed)
    assert a.std() == pytest.approx(float(c.sigma(2.0)), rel=0.2)


def test_camera_rotation_looking_down_the_x_axis():
    R = camera_rotation_looking([math.cos(0.96), 0, -math.sin(0.96)]).matrix()
    assert np.allclose(R[:, 2], [math.cos(0.96), 0, -math.sin(0.96)])
    assert np.allclose(R[:, 0], [0, -1, 0])           # image x: to the right of the view
    assert R[2, 1] < 0                                  # image y (down) points down in World
    with pytest.raises(ConfigError):
        camera_rotation_looking([0, 0, 0])


def test_projection_matches_drakes_depth_image_to_point_cloud():
    rng = np.random.default_rng(2)
    depth = rng.uniform(1.0, 3.0, (48, 64)).astype(np.float32)
    depth[5, 5] = np.inf
    depth[6, 6] = 0.0
    X_WC = RigidTransform(RollPitchYaw(-2.5, 0.1, -1.6), [-1.4, 0.2, 2.1])
    ours = depth_to_points(depth, pixel_rays(INFO), X_WC)
    # Drake's own converter (an independent implementation of the pinhole model).
    builder = DiagramBuilder()
    conv = builder.AddSystem(DepthImageToPointCloud(INFO, PixelType.kDepth32F))
    image = ImageDepth32F(64, 48)
    image.mutable_data[:, :, 0] = depth
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(image)))
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WC)))
    builder.Connect(src.get_output_port(), conv.depth_image_input_port())
    builder.Connect(pose.get_output_port(), conv.camera_pose_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    cloud = conv.point_cloud_output_port().Eval(conv.GetMyContextFromRoot(ctx)).xyzs().T
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    assert ours.shape == cloud.shape == (48 * 64 - 2, 3)
    assert np.allclose(ours, cloud, atol=1e-5)
    # The fast projector (float32, cropping as it goes) agrees with both.
    lo, hi = np.array([-10.0, -10, -10]), np.array([10.0, 10, 10])
    fast, n_valid = DepthProjector(INFO)(depth, X_WC, lo, hi)
    assert n_valid == 48 * 64 - 2
    assert np.allclose(fast, ours, atol=1e-5)
    lo[2] = 0.5
    cropped, _ = DepthProjector(INFO)(depth, X_WC, lo, hi)
    assert np.array_equal(cropped, fast[fast[:, 2] >= 0.5]) or np.allclose(
        cropped, fast[fast[:, 2] >= 0.5], atol=1e-6)


def test_projection_rejects_a_wrong_image_size():
    with pytest.raises(DataError, match="intrinsics are 64 x 48"):
        depth_to_points(np.ones((10, 10)), pixel_rays(INFO), RigidTransform())
