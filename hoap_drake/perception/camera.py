"""The room's RGB-D camera: Drake's `RgbdSensor` (VTK, headless) and a depth-noise system after it.

Thesis 6.2.1 (an Asus Xtion-class sensor mounted high in the room, tilted down).

- `AddRoomCamera`: the sensor and its `DepthNoise` in a diagram; `camera_info`,
  `camera_rotation_looking` (R_WC from where the camera looks; Drake's convention, +z along
  the optical axis, +x right, +y down).
- `DepthNoise` (ports ``depth_image`` -> ``depth_image``), `add_depth_noise`,
  `DepthNoiseConfig`: Gaussian depth error ``sigma(z) = a + b z^2``, range limits and
  dropout, seeded per frame (``default_rng([seed, round(t * fps)])``).
- `pixel_rays`, `depth_to_points`, `DepthProjector`: depth image -> points in World.

Derivations and findings: docs/chapter6.md#room-camera
"""

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import RenderEngineVtkParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.sensors import ApplyCameraConfig, CameraConfig, CameraInfo, ImageDepth32F

from hoap_drake.errors import ConfigError, DataError


@dataclasses.dataclass
class DepthNoiseConfig:
    """The depth error model of docs/chapter6.md#room-camera (SI units).

    Attributes:
      sigma_near: standard deviation of the depth error at ``range_near``, m.
      range_near: m.
      sigma_far: standard deviation at ``range_far``, m.
      range_far: m.
      min_range: depths below this are invalid (0, Drake's "too close"), m.
      max_range: depths beyond this are invalid (+inf, Drake's "too far"), m.
      dropout: fraction of the remaining pixels made invalid (+inf) at random.
      enabled: False passes the rendered depth through unchanged (ranges still applied).
    """

    sigma_near: float = 0.003
    range_near: float = 0.5
    sigma_far: float = 0.04
    range_far: float = 5.0
    min_range: float = 0.5
    max_range: float = 5.0
    dropout: float = 0.002
    enabled: bool = True

    def validate(self, where: str = "noise") -> "DepthNoiseConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        for name in ("sigma_near", "sigma_far", "range_near", "range_far", "min_range",
                     "max_range", "dropout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"{where}.{name} must be a finite number >= 0, got {value!r}")
        if not self.range_far > self.range_near:
            raise ConfigError(f"{where}: range_far ({self.range_far}) must exceed range_near "
                              f"({self.range_near})")
        if self.sigma_far < self.sigma_near:
            raise ConfigError(f"{where}: sigma_far ({self.sigma_far}) must be >= sigma_near "
                              f"({self.sigma_near}): the error grows with range")
        if not self.max_range > self.min_range:
            raise ConfigError(f"{where}: max_range ({self.max_range}) must exceed min_range "
                              f"({self.min_range})")
        if not self.dropout < 1:
            raise ConfigError(f"{where}.dropout must be < 1, got {self.dropout}")
        return self

    def coefficients(self) -> tuple[float, float]:
        """(a, b) of sigma(z) = a + b z^2."""
        b = (self.sigma_far - self.sigma_near) / (self.range_far ** 2 - self.range_near ** 2)
        return self.sigma_near - b * self.range_near ** 2, b

    def sigma(self, z):
        """Standard deviation of the depth error at depth z, m."""
        a, b = self.coefficients()
        return a + b * np.asarray(z, dtype=float) ** 2


def add_depth_noise(depth: np.ndarray, config: DepthNoiseConfig,
                    rng: np.random.Generator) -> np.ndarray:
    """The noisy copy of a depth image (H x W, m; inf / 0 / NaN invalid), float32."""
    d = np.array(depth, dtype=np.float32, copy=True)
    valid = np.isfinite(d) & (d > 0)
    z = d[valid].astype(np.float64)
    if config.enabled:
        z = z + rng.standard_normal(z.shape) * config.sigma(z)
    out = np.full(d.shape, np.inf, dtype=np.float32)
    out[(d == 0)] = 0.0
    vals = np.where(z < config.min_range, 0.0, np.where(z > config.max_range, np.inf, z))
    if config.dropout > 0:
        vals = np.where(rng.random(z.shape) < config.dropout, np.inf, vals)
    out[valid] = vals
    return out


def camera_rotation_looking(direction, right=None) -> RotationMatrix:
    """R_WC of a camera whose optical axis (+Cz) points along `direction` (World) and whose image
    +x points along `right` (default: level, so the image is not rolled)."""
    z = np.asarray(direction, dtype=float)
    if z.shape != (3,) or not np.linalg.norm(z) > 0:
        raise ConfigError(f"camera direction {direction!r} must be a nonzero 3-vector")
    z = z / np.linalg.norm(z)
    if right is None:
        right = np.cross(z, [0.0, 0.0, 1.0])
        if np.linalg.norm(right) < 1e-9:
            right = np.array([0.0, -1.0, 0.0])
    x = np.asarray(right, dtype=float)
    x = x - z * (x @ z)
    x = x / np.linalg.norm(x)
    return RotationMatrix(np.column_stack([x, np.cross(z, x), z]))


def camera_info(config: CameraConfig) -> CameraInfo:
    """The depth camera's intrinsics from a CameraConfig."""
    return config.MakeCameras()[1].core().intrinsics()


def pixel_rays(info: CameraInfo) -> np.ndarray:
    """(H, W, 3) rays in C with unit z: p_C = depth * ray."""
    v, u = np.mgrid[0:info.height(), 0:info.width()]
    return np.stack([(u - info.center_x()) / info.focal_x(),
                     (v - info.center_y()) / info.focal_y(),
                     np.ones(u.shape)], axis=-1)


def depth_to_points(depth: np.ndarray, rays: np.ndarray, X_WC: RigidTransform) -> np.ndarray:
    """The valid pixels of a depth image (H x W, m) as points in World, (N, 3).

    `rays` is `pixel_rays(info)`; invalid pixels (0, inf, NaN) are dropped.
    """
    d = np.asarray(depth)
    if d.ndim == 3:
        d = d[:, :, 0]
    if d.shape != rays.shape[:2]:
        raise DataError(f"depth image is {d.shape[1]} x {d.shape[0]} pixels but the camera's "
                        f"intrinsics are {rays.shape[1]} x {rays.shape[0]}")
    valid = np.isfinite(d) & (d > 0)
    p_C = rays[valid] * d[valid][:, None]
    R = X_WC.rotation().matrix()
    return p_C @ R.T + X_WC.translation()


class DepthNoise(LeafSystem):
    """Adds the range-dependent depth error of `DepthNoiseConfig` to a depth image.

    .. pydrake_system::

        name: DepthNoise
        input_ports:
        - depth_image
        output_ports:
        - depth_image

    Input ``depth_image``: ImageDepth32F (m), e.g. RgbdSensor's ``depth_image_32f``.
    Output ``depth_image``: ImageDepth32F (m), the noisy image; frame k = round(t * fps) is drawn
    from ``default_rng([seed, k])``.
    """

    def __init__(self, config: DepthNoiseConfig, width: int, height: int, fps: float, seed: int):
        super().__init__()
        self._config = config.validate()
        self._fps = float(fps)
        self._seed = int(seed)
        image = AbstractValue.Make(ImageDepth32F(width, height))
        self._in = self.DeclareAbstractInputPort("depth_image", image)
        self.DeclareAbstractOutputPort("depth_image", lambda: AbstractValue.Make(
            ImageDepth32F(width, height)), self._calc)

    def frame_index(self, t: float) -> int:
        return int(round(t * self._fps))

    def _calc(self, context, output):
        clean = self._in.Eval(context)
        rng = np.random.default_rng([self._seed, self.frame_index(context.get_time())])
        noisy = add_depth_noise(np.asarray(clean.data)[:, :, 0], self._config, rng)
        image = output.get_mutable_value()
        image.mutable_data[:, :, 0] = noisy


def AddRoomCamera(builder, config: CameraConfig, noise: DepthNoiseConfig, seed: int,
                  plant=None, scene_graph=None, lcm_buses=None):
    """Adds the camera of `config` (a VTK renderer when none is named) and a `DepthNoise` after
    its depth image; returns (RgbdSensor, DepthNoise). Without `lcm_buses`, the camera's bus is
    a null one (no LCM traffic); a diagram that makes buses elsewhere too must pass them.

    The sensor is Drake's ``rgbd_sensor_{name}``; the noise system is ``{name}.depth_noise``.
    """
    if not config.depth:
        raise ConfigError(f"camera {config.name!r}: depth must be true (the front end needs the "
                          "depth image)")
    if not config.renderer_class:
        config.renderer_class = RenderEngineVtkParams()
    buses = lcm_buses if lcm_buses is not None else ApplyLcmBusConfig({config.lcm_bus: None},
                                                                       builder)
    try:
        ApplyCameraConfig(config, builder, lcm_buses=buses, plant=plant, scene_graph=scene_graph)
    except RuntimeError as e:
        raise ConfigError(f"camera {config.name!r}: {' '.join(str(e).split())}") from e
    sensor = builder.GetSubsystemByName(f"rgbd_sensor_{config.name}")
    noisy = builder.AddSystem(DepthNoise(noise, config.width, config.height, config.fps, seed))
    noisy.set_name(f"{config.name}.depth_noise")
    builder.Connect(sensor.depth_image_32F_output_port(), noisy.get_input_port())
    return sensor, noisy


class DepthProjector:
    """Depth image -> points in World inside a box, fast: the pixel rays rotated into World are
    cached for the last camera pose, and validity and the crop are tested in one pass (float32).
    """

    def __init__(self, info: CameraInfo):
        self._rays = pixel_rays(info).reshape(-1, 3).astype(np.float32)
        self._shape = (info.height(), info.width())
        self._pose = None
        self._rays_W = None

    def __call__(self, depth: np.ndarray, X_WC: RigidTransform, lo, hi,
                 columns: bool = False) -> tuple:
        """(points inside [lo, hi], number of valid pixels). The points are K x 3 (float64), or
        with `columns` a tuple of their x, y and z arrays (float32)."""
        d = np.asarray(depth)
        if d.ndim == 3:
            d = d[:, :, 0]
        if d.shape != self._shape:
            raise DataError(f"depth image is {d.shape[1]} x {d.shape[0]} pixels but the camera's "
                            f"intrinsics are {self._shape[1]} x {self._shape[0]}")
        pose = X_WC.GetAsMatrix4()
        if self._pose is None or not np.array_equal(pose, self._pose):
            self._pose = pose
            R = pose[:3, :3].astype(np.float32)
            self._rays_W = [np.ascontiguousarray(self._rays @ R[k]) for k in range(3)]
        d = d.reshape(-1).astype(np.float32, copy=False)
        valid = np.isfinite(d) & (d > 0)
        n_valid = int(np.count_nonzero(valid))
        t = pose[:3, 3]
        keep = valid
        coords = []
        with np.errstate(invalid="ignore"):
            for k in range(3):
                c = d * self._rays_W[k]
                c += np.float32(t[k])
                keep = keep & (c >= lo[k]) & (c <= hi[k])
                coords.append(c)
        idx = np.flatnonzero(keep)
        if columns:
            return tuple(c[idx] for c in coords), n_valid
        out = np.empty((len(idx), 3))
        for k in range(3):
            out[:, k] = coords[k][idx]
        return out, n_valid
