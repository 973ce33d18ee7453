"""``DoorLearnConfig``: the settings of the door learning (thesis 4.3; SI units), loadable with
pydrake's ``yaml_load_typed`` (the ``door`` scenario's ``learning`` block).

Derivations and findings: docs/chapter4.md#sequential-imitation-and-innovation
"""

import dataclasses
import math

from hoap_drake.errors import ConfigError
from hoap_drake.learning.door.plan import STATE_NAMES
from hoap_drake.learning.door.rewards import RewardSettings

__all__ = ["DoorLearnConfig"]


@dataclasses.dataclass
class DoorLearnConfig:
    """Settings of ``learn_door`` (loadable with pydrake's ``yaml_load_typed``; SI units).

    Fields:
      seed: seeds the demonstrations (when generated), the GMMs and every DE run.
      robot_start: the robot's COM pose (x, y, theta) in D at the start, m, m, rad.
      rho: human door width / robot door width (0.90 / 0.44).
      selector_substates: z of 4.3.2.
      gmm_method: "bm" (Binary Merging) or "bic"; gmm_max_components: the largest K tried.
      eps, W: eq. 4.13-4.14 (human units, m^2 and 1/m^2, 1/rad^2); door_scale, knob_scale,
        antiknob_distance, antiknob_width: the task terms (docs/chapter4.md#door-rewards,
        reading 5), m.
      samples_per_episode: M, states scored per episode.
      hand_via_points: free via points of the grasp (before the knob) and of the release.
      hand_episode_time: duration of one hand episode, s.
      step_time, step_length, max_step_length, max_step_yaw: the walking gait
        (hoap_drake.walking.footsteps.GaitConfig), s, m, m, rad.
      max_door_step: the largest door angle gained in one pull_back step, rad.
      max_episodes: the most episodes of one COM behaviour.
      body_radius: the robot's disc about the COM, m; reach_fraction: reach_max / full arm.
      pass_margin: clearance beyond the robot's width when the door is passed, m.
      de_population, de_generations: DE of each local (per episode) program.
      global_population, global_generations: DE of the global programs (0 generations: skip).
      global_box: half-width of the global programs' box about the local answer, m and rad.
      innovation_box: half-width of the innovation's perturbation of each decision, m and rad.
      demo_participants, demo_trials: the synthetic set generated when no folder is given.
    """

    seed: int = 0
    robot_start: list[float] = dataclasses.field(default_factory=lambda: [0.50, 0.60, -math.pi / 2])
    rho: float = 0.90 / 0.44
    selector_substates: int = 10
    gmm_method: str = "bm"
    gmm_max_components: int = 6
    eps: float = 0.0025
    W: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 0.1, 1.0, 1.0, 1.0])
    door_scale: float = 0.10
    knob_scale: float = 0.10
    antiknob_distance: float = 0.15
    antiknob_width: float = 0.03
    samples_per_episode: int = 8
    hand_via_points: int = 2
    hand_episode_time: float = 1.0
    step_time: float = 0.8
    step_length: float = 0.04
    max_step_length: float = 0.1618
    max_step_yaw: float = 0.2
    max_door_step: float = 0.12
    max_episodes: int = 12
    body_radius: float = 0.14
    reach_fraction: float = 0.9
    pass_margin: float = 0.02
    de_population: int = 16
    de_generations: int = 25
    global_population: int = 24
    global_generations: int = 15
    global_box: float = 0.01
    innovation_box: float = 0.02
    demo_participants: int = 9
    demo_trials: int = 10

    def validate(self) -> "DoorLearnConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        if len(self.robot_start) != 3 or not all(math.isfinite(float(v))
                                                 for v in self.robot_start):
            raise ConfigError(f"DoorLearnConfig.robot_start = {self.robot_start!r}: give "
                              "(x, y, theta) in D, m and rad")
        if len(self.W) != len(STATE_NAMES):
            raise ConfigError(f"DoorLearnConfig.W: give {len(STATE_NAMES)} weights "
                              f"{STATE_NAMES}, got {len(self.W)}")
        if self.gmm_method not in ("bm", "bic"):
            raise ConfigError(f"DoorLearnConfig.gmm_method = {self.gmm_method!r}: 'bm' or 'bic'")
        for name in ("rho", "eps", "hand_episode_time", "step_time", "step_length",
                     "max_step_length", "max_step_yaw", "max_door_step", "body_radius",
                     "global_box", "innovation_box"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"DoorLearnConfig.{name} = {v!r}: must be positive")
        if not 0.0 < self.reach_fraction <= 1.0:
            raise ConfigError(f"DoorLearnConfig.reach_fraction = {self.reach_fraction}: give a "
                              "fraction in (0, 1]")
        for name in ("samples_per_episode", "hand_via_points", "max_episodes",
                     "selector_substates", "demo_participants", "demo_trials"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"DoorLearnConfig.{name} must be at least 1")
        if int(self.de_population) < 5 or int(self.global_population) < 5:
            raise ConfigError("DoorLearnConfig: de_population and global_population must be >= 5")
        if int(self.de_generations) < 1 or int(self.global_generations) < 0:
            raise ConfigError("DoorLearnConfig: de_generations >= 1, global_generations >= 0")
        return self

    def reward_settings(self, scale: float = 1.0) -> RewardSettings:
        return RewardSettings(W=tuple(self.W), eps=self.eps, door_scale=self.door_scale,
                              knob_scale=self.knob_scale,
                              antiknob_distance=self.antiknob_distance,
                              antiknob_width=self.antiknob_width, scale=scale)
