"""The vision tracker's model and the spline smoothing of its tracks (thesis 2.4.1).

The thesis tracked colour tags with a camera, filtered them (Kalman) and smoothed them with a
third-order spline. Here the tags come from the clip's forward kinematics
(`hoap_drake.mimic.clip.tag_positions`) and `track` makes them what a camera in the room would
give:

- seeded Gaussian noise whose standard deviation grows with the squared distance to the camera
  (a stereo or depth camera's depth error): ``sigma(d) = noise_std_1m (d / 1 m)^2``, at least
  ``min_noise_std``;
- dropouts (occlusions): per tag, a Poisson process of ``dropout_rate`` (1/s) starts gaps whose
  lengths are uniform in ``dropout_duration`` (0.1-0.5 s); a missing sample is NaN.

`spline_smooth` is the third-order spline: a cubic smoothing spline per coordinate
(scipy `make_splrep`, weights 1/sigma, smoothing ``s = N``, the chi-square expectation) giving
positions and velocities at any time. The Kalman filter before it is the project's
(`hoap_drake.learning.demos.kalman`), called by the dance task (the chapters do not import each
other).

Derivations and findings: docs/dance.md#tracking
"""


import dataclasses

import numpy as np
from scipy.interpolate import make_splrep

from hoap_drake.errors import ConfigError, DataError, require_number

__all__ = ["TrackerConfig", "noise_std", "track", "spline_smooth"]


@dataclasses.dataclass
class TrackerConfig:
    """The camera and its tracker.

    Attributes:
      camera_position: where the camera stands in World, m, relative to the clip's first
        pelvis position on the floor (the default: 2.5 m in front, 1.2 m high).
      noise_std_1m: the tags' position noise at 1 m from the camera (std per axis), m.
      min_noise_std: the noise floor, m.
      dropout_rate: occlusions started per second per tag, 1/s.
      dropout_duration: [shortest, longest] occlusion, s.
    """

    camera_position: list[float] = dataclasses.field(default_factory=lambda: [2.5, 0.0, 1.2])
    noise_std_1m: float = 0.002
    min_noise_std: float = 0.002
    dropout_rate: float = 0.3
    dropout_duration: list[float] = dataclasses.field(default_factory=lambda: [0.1, 0.5])

    def validate(self, where: str = "tracker") -> None:
        if len(self.camera_position) != 3:
            raise ConfigError(f"{where}.camera_position must be [x, y, z] in m")
        for i, v in enumerate(self.camera_position):
            require_number(v, f"{where}.camera_position[{i}]", -10.0, 10.0, unit="m")
        require_number(self.noise_std_1m, f"{where}.noise_std_1m", 0.0, 0.1, unit="m")
        require_number(self.min_noise_std, f"{where}.min_noise_std", 0.0, 0.1, lo_open=True,
                       unit="m", why="the Kalman filter needs a positive measurement noise")
        require_number(self.dropout_rate, f"{where}.dropout_rate", 0.0, 10.0, unit="1/s")
        if len(self.dropout_duration) != 2:
            raise ConfigError(f"{where}.dropout_duration must be [shortest, longest] in s")
        lo, hi = self.dropout_duration
        require_number(lo, f"{where}.dropout_duration[0]", 0.0, 2.0, unit="s")
        require_number(hi, f"{where}.dropout_duration[1]", lo, 2.0, unit="s",
                       why="the longest gap, at least the shortest")


def noise_std(p_WT: np.ndarray, p_WC, config: TrackerConfig) -> np.ndarray:
    """The noise std (m) of each tag (..., 3) -> (...,), seen by a camera at p_WC."""
    d = np.linalg.norm(np.asarray(p_WT) - np.asarray(p_WC, dtype=float), axis=-1)
    return np.maximum(config.noise_std_1m * d ** 2, config.min_noise_std)


def track(t: np.ndarray, p_WT: np.ndarray, config: TrackerConfig, rng: np.random.Generator,
          *, origin=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """What the camera gives for the tags `p_WT` (N, M, 3) at times `t` (N,).

    Returns (measured (N, M, 3) with NaN rows where a tag is occluded, sigma (N, M) the noise
    std the tracker reports, m). `origin` (x, y) is where the camera's position is measured
    from (the clip's first pelvis position).
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p_WT, dtype=float)
    if p.ndim != 3 or p.shape[0] != t.size or p.shape[2] != 3:
        raise DataError(f"track: tags of shape {p.shape} for {t.size} times; expected (N, M, 3)")
    p_WC = np.asarray(config.camera_position, dtype=float) + np.r_[origin, 0.0]
    sigma = noise_std(p, p_WC, config)
    z = p + rng.normal(size=p.shape) * sigma[..., None]
    lo, hi = config.dropout_duration
    T = t[-1] - t[0]
    for m in range(p.shape[1]):
        n = rng.poisson(config.dropout_rate * T) if config.dropout_rate > 0 else 0
        starts = t[0] + rng.uniform(0.0, T, size=n)
        lengths = rng.uniform(lo, hi, size=n)
        for s, L in zip(starts, lengths):
            z[(t >= s) & (t < s + L), m, :] = np.nan
    return z, sigma


def spline_smooth(t: np.ndarray, z: np.ndarray, sigma, t_eval=None):
    """The third-order smoothing spline through tracks `z` (N, ...) with stds `sigma`
    (anything that broadcasts to z, m), evaluated at `t_eval` (default t).

    Returns (position, velocity), each (len(t_eval), ...) in m and m/s. NaN samples are
    skipped (a track needs at least 4 finite samples).
    """
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    te = t if t_eval is None else np.asarray(t_eval, dtype=float)
    s = np.broadcast_to(np.asarray(sigma, dtype=float), z.shape)
    zf, sf = z.reshape(t.size, -1), s.reshape(t.size, -1)
    pos = np.empty((te.size, zf.shape[1]))
    vel = np.empty_like(pos)
    for j in range(zf.shape[1]):
        ok = np.isfinite(zf[:, j])
        if ok.sum() < 4:
            raise DataError(f"spline_smooth: track {j} has {int(ok.sum())} finite samples; "
                            "a cubic spline needs at least 4")
        spl = make_splrep(t[ok], zf[ok, j], w=1.0 / sf[ok, j], k=3, s=float(ok.sum()))
        pos[:, j] = spl(te)
        vel[:, j] = spl.derivative()(te)
    shape = (te.size,) + z.shape[1:]
    return pos.reshape(shape), vel.reshape(shape)
