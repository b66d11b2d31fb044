"""The hold: a frozen policy flown 180 s from 0.5 m to the target, scored
against PD^2-T_2 on the same disturbances (what ``blimp learn`` reports as
its hold ratio)."""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional

import numpy as np

from blimp_rl import _native
from blimp_rl.config import ConfigLike, config_arguments
from blimp_rl.env import BlimpAltitudeEnv

#: The hold of ``blimp learn`` (180 s from 0.5 m), as the native module
#: defines it.
HOLD_SECONDS: float = _native.HOLD_SECONDS
HOLD_START_M: float = _native.HOLD_START_M

Policy = Callable[[np.ndarray, Dict[str, Any]], Any]


def pd2t2_hold(
    seed: int,
    config: ConfigLike = None,
    seconds: float = HOLD_SECONDS,
    start_m: float = HOLD_START_M,
) -> Dict[str, Any]:
    """PD^2-T_2's hold on ``seed`` (its figures: ``rms_error_m``, ...)."""
    path, text = config_arguments(config)
    return _native.pd2t2_hold(int(seed), float(seconds), float(start_m), path=path, json=text)


def hold(
    policy: Policy,
    seed: int,
    config: ConfigLike = None,
    seconds: float = HOLD_SECONDS,
    start_m: float = HOLD_START_M,
    decision_period_s: Optional[float] = None,
) -> Dict[str, Any]:
    """Fly ``policy(observation, info) -> action`` for ``seconds`` from
    ``start_m`` on ``seed`` and PD^2-T_2 on the same disturbances; the
    policy's figures, PD^2-T_2's and ``ratio`` (RMS over PD^2-T_2's).

    The policy decides every ``decision_period_s`` seconds; by default
    ``[learn] hold_decision_period_s`` (0.1 s), as in ``blimp learn``'s
    hold. Pass the control period to fly it as it learned."""
    if decision_period_s is None:
        decision_period_s = BlimpAltitudeEnv(config=config).hold_decision_period_s
    env = BlimpAltitudeEnv(
        config=config, start_height_m=start_m, decision_period_s=decision_period_s
    )
    observation, info = env.reset(seed=int(seed))
    for _ in range(int(round(seconds / env.control_period_s))):
        observation, _, terminated, _, info = env.step(policy(observation, info))
        if terminated:
            break
    flown = env.hold_summary()
    reference = pd2t2_hold(seed, config, seconds, start_m)
    return {
        **flown,
        "pd2t2": reference,
        "ratio": flown["rms_error_m"] / reference["rms_error_m"],
    }
