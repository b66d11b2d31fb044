"""blimp-rl from Python: model-free altitude control of an indoor blimp.

The simulator and Kalman filter behind the Gymnasium API
(:class:`BlimpAltitudeEnv`, registered as ``blimp_rl/BlimpAltitude-v0``) and
a scikit-learn-style Gaussian process (:class:`GaussianProcessRegressor`),
the GP Monte Carlo learner of ``blimp learn`` (:class:`GpMonteCarlo`) and
``blimp fly`` over a link (:func:`fly`), all backed by the same Rust crates
the ``blimp`` command line uses.
"""

from blimp_rl._native import __version__
from blimp_rl.env import BlimpAltitudeEnv
from blimp_rl.gp import GaussianProcessRegressor
from blimp_rl.learner import GpMonteCarlo
from blimp_rl.hold import hold, pd2t2_hold
from blimp_rl.fly import fly
from blimp_rl.config import default_config_toml, default_control_period_s, check_config

__all__ = [
    "BlimpAltitudeEnv",
    "GaussianProcessRegressor",
    "GpMonteCarlo",
    "check_config",
    "fly",
    "hold",
    "pd2t2_hold",
    "default_config_toml",
    "default_control_period_s",
    "__version__",
]


def _register() -> None:
    import gymnasium

    from blimp_rl.hold import HOLD_SECONDS

    env_id = "blimp_rl/BlimpAltitude-v0"
    if env_id not in gymnasium.registry:
        gymnasium.register(
            id=env_id,
            entry_point="blimp_rl.env:BlimpAltitudeEnv",
            # The hold of `blimp learn`: 180 s at the default control period
            # (360 steps of 0.5 s). An environment made with another period
            # keeps this step count; pass `max_episode_steps` to `make` then.
            max_episode_steps=int(round(HOLD_SECONDS / default_control_period_s())),
        )


_register()
