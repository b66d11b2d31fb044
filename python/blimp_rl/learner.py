"""GP Monte Carlo: the learner of ``blimp learn`` (Rottmann et al.'s Table I
in its online form, with this project's safety rule and exploration), run
from Python one decision at a time."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

import numpy as np

from blimp_rl import _native
from blimp_rl.config import ConfigLike, config_arguments


class GpMonteCarlo:
    """The GP Monte Carlo learner with the same defaults as ``blimp learn``.

    ``learn(env, seconds)`` flies an environment with the observation of
    :class:`blimp_rl.BlimpAltitudeEnv` (``d`` and ``v`` from the filter),
    deciding every step and learning online as the command line does: on
    ``BlimpAltitudeEnv`` with the same configuration and seeds it learns
    exactly the model ``blimp learn --seed S`` learns. ``act`` is one such
    decision; ``predict`` is the frozen greedy policy in Stable-Baselines3's
    style; ``save`` and ``load`` use the CLI's ``model.json``.

    The learner's returns use the paper's reward, ``-|d|`` of the state it
    decided in (what ``BlimpAltitude-v0`` returns one step later as the
    reward of that step): ``observe`` records an environment's rewards for
    the learning statistics but they are not what is learned from.
    """

    def __init__(self, config: ConfigLike = None, seed: int = 0) -> None:
        path, text = config_arguments(config)
        self._start(_native.Learner(int(seed), path=path, json=text), int(seed))

    def _start(self, native: "_native.Learner", seed: int) -> None:
        self._native = native
        self.seed = seed
        self._t_s = 0.0
        self._decided = False
        self._t_offset_s = 0.0
        self.rewards: list = []

    @classmethod
    def load(cls, path: "os.PathLike[str] | str") -> "GpMonteCarlo":
        """A frozen learner from a ``model.json`` (of ``blimp learn`` or ``save``)."""
        learner = cls.__new__(cls)
        learner._start(_native.Learner.load(os.fspath(path)), 0)
        return learner

    def save(self, path: "os.PathLike[str] | str") -> None:
        """Write ``model.json``: ``blimp eval --controller model:PATH`` flies it."""
        self._native.save(os.fspath(path))

    @property
    def control_period_s(self) -> float:
        return self._native.control_period_s

    @property
    def samples(self) -> int:
        """Samples in the GP Q-function."""
        return self._native.samples

    @property
    def returns(self) -> int:
        """Returns learned from so far."""
        return self._native.returns

    @property
    def learning(self) -> bool:
        return self._native.learning

    def freeze(self) -> None:
        """Stop exploring and learning: the greedy policy from now on."""
        self._native.freeze()

    def act(
        self, observation: Any, info: Optional[Dict[str, Any]] = None, dtype: Any = np.float32
    ) -> np.ndarray:
        """The action for ``observation`` (``[d, v]``), learning first from
        the returns completed so far. With ``info`` from
        ``BlimpAltitudeEnv`` its flight time, full-precision state and the
        estimate's age are used; otherwise time advances one control period
        per call after the first. The action is a float32 array, as the
        action space's; ``dtype=np.float64`` gives the learner's exact
        command (what the CLI applies: float32 moves a command by up to 3e-8)."""
        if info is not None and "t_s" in info:
            t_s = float(info["t_s"]) + self._t_offset_s
            d = float(info.get("offset_m", observation[0]))
            v = float(info.get("velocity_mps", observation[1]))
            age = float(info.get("reading_age_s", 0.0))
        else:
            t_s = self._t_s + (self.control_period_s if self._decided else 0.0)
            d, v, age = float(observation[0]), float(observation[1]), 0.0
        self._t_s = t_s
        self._decided = True
        action, _epsilon, _random = self._native.act(t_s, d, v, age)
        return np.array([action], dtype=dtype)

    def observe(self, reward: float) -> None:
        """Record the environment's reward for the last action (statistics only)."""
        self.rewards.append(float(reward))

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> Tuple[np.ndarray, None]:
        """Stable-Baselines3's ``predict``: the greedy action(s) under the
        safety rule for one observation or a batch (rows ``[d, v]``), and no
        recurrent state. The greedy policy never explores, whatever
        ``deterministic`` says. The default learner's Q-function also takes
        the command in force as an input; an observation has none, so this
        is its policy of ``(d, v)`` alone, the command it keeps choosing
        there (the fixed point ``policy_grid`` and the policy error use). To
        fly the policy as ``blimp learn``'s hold does, with each decision
        after the command before it, ``freeze`` and call ``act``."""
        obs = np.asarray(observation, dtype=np.float64)
        batch = obs.reshape(-1, 2)
        actions = np.array(
            [[self._native.greedy(float(d), float(v))] for d, v in batch], dtype=np.float32
        )
        return (actions if obs.ndim == 2 else actions[0]), None

    def policy_grid(self, d_values: Any, v_values: Any) -> np.ndarray:
        """The greedy policy on a grid: ``result[i, j]`` is the action at
        ``(d_values[i], v_values[j])``."""
        return self._native.policy_grid(
            np.ascontiguousarray(d_values, dtype=np.float64),
            np.ascontiguousarray(v_values, dtype=np.float64),
        )

    def learn(self, env: Any, seconds: float = 300.0, seed: Optional[int] = None) -> Dict[str, Any]:
        """Fly ``env`` for ``seconds`` of its time, learning online: reset
        (on ``seed``, default the learner's), decide, then step and decide
        every control period. An episode that ends (a terminal state or a
        time limit) is reset and learning goes on, with no return joined
        across the gap. Returns what the flight did."""
        steps = int(round(seconds / self.control_period_s))
        env = _without_time_limit(env, steps)
        observation, info = env.reset(seed=self.seed if seed is None else seed)
        self._native.reset()
        self._t_offset_s = 0.0
        self._decided = False
        # The exact commands, so that the flight is the CLI's to the bit.
        action = self.act(observation, info, dtype=np.float64)
        collisions, episodes, total = 0, 1, 0.0
        for _ in range(steps):
            observation, reward, terminated, truncated, info = env.step(action)
            self.observe(reward)
            total += reward
            if terminated or truncated:
                collisions += int(info.get("collisions", 0))
                self._t_offset_s = self._t_s + self.control_period_s
                self._native.interrupt()
                observation, info = env.reset()
                episodes += 1
            action = self.act(observation, info, dtype=np.float64)
        collisions += int(info.get("collisions", 0))
        return {
            "seconds": steps * self.control_period_s,
            "samples": self.samples,
            "returns": self.returns,
            "episodes": episodes,
            "collisions": collisions,
            "mean_reward": total / max(steps, 1),
        }


def _without_time_limit(env: Any, steps: int) -> Any:
    """``env`` without an outer Gymnasium ``TimeLimit`` that would end the
    flight before ``steps`` (``gymnasium.make`` adds one from the
    registration's ``max_episode_steps``): learning online is one flight
    from switch-on, as ``blimp learn`` flies it, and a reset in the middle
    would make another run. Peeled with a warning that says so; a time
    limit deeper in the wrappers cannot be peeled and is refused."""
    import warnings

    try:
        from gymnasium.wrappers import TimeLimit
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return env
    limit = lambda e: getattr(e, "_max_episode_steps", None)  # noqa: E731
    while isinstance(env, TimeLimit) and (limit(env) or 0) < steps:
        warnings.warn(
            f"GpMonteCarlo.learn: the env's TimeLimit (max_episode_steps={limit(env)}) "
            f"would reset the flight before its {steps} steps; learning flies the env "
            "inside it, as `blimp learn` does (gymnasium.make(..., max_episode_steps=N) "
            "or env.unwrapped avoid this warning)",
            stacklevel=3,
        )
        env = env.env
    inner = getattr(env, "env", None)
    while inner is not None:
        if isinstance(inner, TimeLimit) and (limit(inner) or 0) < steps:
            raise ValueError(
                f"GpMonteCarlo.learn: a TimeLimit (max_episode_steps={limit(inner)}) inside "
                f"the env's wrappers would reset the flight before its {steps} steps: "
                "pass an env without it"
            )
        inner = getattr(inner, "env", None)
    return env
