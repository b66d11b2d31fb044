"""The Gymnasium environment: the default (or a configured) simulated blimp
and its Kalman filter, one control period per step."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from blimp_rl import _native
from blimp_rl.config import ConfigLike, config_arguments

#: The motors' command range (both rotors together, normalised thrust).
COMMAND_LIMIT = 0.8
#: How far the filter's height may stray outside the hall before the
#: filter starts over (``ESTIMATE_MARGIN_M`` of blimp-estimate), metres.
ESTIMATE_MARGIN_M = 0.5
#: The observation's velocity bound, m/s: above the filter's fastest
#: plausible speed (``[filter] reinit_max_speed_mps`` = 1.5 m/s); the blimp
#: itself stays below ~0.4 m/s.
VELOCITY_LIMIT_MPS = 2.0
#: Size of the ``rgb_array`` altitude strip, pixels.
STRIP_SIZE = (160, 480)
#: Periods shown in the strip.
STRIP_PERIODS = 240


class BlimpAltitudeEnv(gym.Env):
    """Hold a simulated indoor blimp at its target altitude.

    Observation (``Box`` of float32, shape ``(2,)``): the Kalman filter's
    ``d = h - h*`` in metres (bounded by the hall, 0.5 m beyond it either
    way) and its vertical velocity ``v`` in m/s (bounded by +-2 m/s): what
    the blimp knows from its 1 cm range readings, never the true state.

    Action (``Box([-0.8], [0.8])``): the motor command, held for one
    control period (``[learn] control_period_s``, 0.5 s by default), or
    for ``decision_period_s`` seconds when that is given (``hold`` flies
    ``[learn] hold_decision_period_s``, 0.1 s, as ``blimp learn``'s hold
    does). The space is the motor's own range (the paper's, Sec. VI), not
    ``[-1, 1]``: a command means the same here, in ``blimp learn`` and on
    the gondola. Agents that want a normalised space (stable-baselines3's
    env checker warns) wrap the env:
    ``gymnasium.wrappers.RescaleAction(env, -1.0, 1.0)``.

    Reward: ``-|d|`` per step, with the filter's ``d`` (the paper's reward,
    as the learner sees it); ``info["true_offset_m"]`` has the true one.

    ``terminated`` is set on a floor or ceiling contact only with
    ``terminate_on_collision=True`` (online learning flies through them, as
    ``blimp learn`` does); ``truncated`` comes from Gymnasium's
    ``TimeLimit`` (for ``blimp_rl/BlimpAltitude-v0``, 180 s of the default
    control period, 360 steps: the hold of ``blimp learn``).

    ``reset(seed=S)`` starts the simulator's random streams from ``S``: the
    same seed and commands fly exactly what ``blimp sim --seed S`` flies.
    ``config`` is a TOML file's path or a dict over the defaults, checked
    by the same rules as the CLI (``ValueError`` naming a bad field);
    ``start_height_m`` overrides its start height (the hold starts at 0.5 m).
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        config: ConfigLike = None,
        render_mode: Optional[str] = None,
        terminate_on_collision: bool = False,
        start_height_m: Optional[float] = None,
        decision_period_s: Optional[float] = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r}: must be one of {self.metadata['render_modes']}"
            )
        path, text = config_arguments(config)
        self._sim = _native.Simulation(
            path=path,
            json=text,
            start_height_m=start_height_m,
            decision_period_s=decision_period_s,
        )
        self.render_mode = render_mode
        self.terminate_on_collision = bool(terminate_on_collision)
        self.control_period_s = self._sim.control_period_s
        self.hold_decision_period_s = self._sim.hold_decision_period_s
        self.target_m = self._sim.target_m
        floor_m, ceiling_m = self._sim.height_range_m
        self.height_range_m = (floor_m, ceiling_m)
        low = np.array(
            [floor_m - self.target_m - ESTIMATE_MARGIN_M, -VELOCITY_LIMIT_MPS],
            dtype=np.float32,
        )
        high = np.array(
            [ceiling_m - self.target_m + ESTIMATE_MARGIN_M, VELOCITY_LIMIT_MPS],
            dtype=np.float32,
        )
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.action_space = spaces.Box(
            low=-COMMAND_LIMIT, high=COMMAND_LIMIT, shape=(1,), dtype=np.float32
        )
        self._collisions = 0
        self._history: List[Tuple[float, float, float]] = []
        self._last: Any = None

    def _observation(self, period: Any) -> np.ndarray:
        observation = np.array([period.offset_m, period.velocity_mps], dtype=np.float32)
        return np.clip(observation, self.observation_space.low, self.observation_space.high)

    def _info(self, period: Any) -> Dict[str, Any]:
        return {
            "t_s": period.t_s,
            # The observation in full precision (it is float32).
            "offset_m": period.offset_m,
            "velocity_mps": period.velocity_mps,
            "true_height_m": period.true_height_m,
            "true_velocity_mps": period.true_velocity_mps,
            "true_offset_m": period.true_height_m - self.target_m,
            "collisions": period.collisions,
            "estimate_ok": period.estimate_ok,
            "reading_age_s": period.reading_age_s,
            "command": period.command,
            "filter": self._sim.filter_stats(),
        }

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:
            # Drawn from the environment's own generator, seeded or not.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        if not 0 <= seed < 2**64:
            raise ValueError(f"seed {seed} must be in [0, 2^64)")
        period = self._sim.reset(int(seed))
        self._collisions = period.collisions
        self._history = [(period.t_s, period.true_height_m, period.offset_m + self.target_m)]
        self._last = period
        return self._observation(period), self._info(period)

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        command = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        period = self._sim.step(command)
        reward = -abs(period.offset_m)
        collided = period.collisions > self._collisions
        self._collisions = period.collisions
        terminated = bool(period.terminated or (self.terminate_on_collision and collided))
        self._history.append((period.t_s, period.true_height_m, period.offset_m + self.target_m))
        del self._history[:-STRIP_PERIODS]
        self._last = period
        return self._observation(period), float(reward), terminated, False, self._info(period)

    def hold_summary(self) -> Dict[str, Any]:
        """The flight since the last reset scored as ``blimp learn`` scores
        its hold, over every sensor tick's true offset: ``rms_error_m``,
        ``rms_error_settled_m`` (after 60 s), ``settling_time_s``,
        ``overshoot_m``, ``collisions``, ``mean_abs_action``."""
        return self._sim.hold_summary()

    def render(self) -> Any:
        if self.render_mode is None or self._last is None:
            return None
        if self.render_mode == "ansi":
            return self._render_text()
        return self._render_strip()

    def _render_text(self) -> str:
        p = self._last
        floor_m, ceiling_m = self.height_range_m
        width = 41
        column = lambda h: int(round((h - floor_m) / (ceiling_m - floor_m) * (width - 1)))
        bar = ["-"] * width
        bar[min(max(column(self.target_m), 0), width - 1)] = "|"
        if np.isfinite(p.true_height_m):
            bar[min(max(column(p.true_height_m), 0), width - 1)] = "o"
        return (
            f"t {p.t_s:7.1f} s  h {p.true_height_m:5.2f} m  d {p.offset_m:+6.2f} m  "
            f"v {p.velocity_mps:+5.2f} m/s  u {p.command:+5.2f}  "
            f"floor [{''.join(bar)}] ceiling  contacts {p.collisions}\n"
        )

    def _render_strip(self) -> np.ndarray:
        """The last periods' true heights (blue) and estimates (orange)
        against the target (grey), floor at the bottom, as an RGB image."""
        rows, cols = STRIP_SIZE
        image = np.full((rows, cols, 3), 255, dtype=np.uint8)
        floor_m, ceiling_m = self.height_range_m
        to_row = lambda h: int(round((ceiling_m - h) / (ceiling_m - floor_m) * (rows - 1)))
        image[min(max(to_row(self.target_m), 0), rows - 1), :, :] = 160
        for k, (_, true_h, est_h) in enumerate(self._history[-STRIP_PERIODS:]):
            col = int(k * (cols - 1) / max(STRIP_PERIODS - 1, 1))
            for h, colour in ((est_h, (230, 120, 20)), (true_h, (30, 90, 200))):
                if np.isfinite(h):
                    r = min(max(to_row(h), 0), rows - 1)
                    image[max(r - 1, 0) : r + 2, col : col + 2, :] = colour
        return image

    def close(self) -> None:
        self._last = None
