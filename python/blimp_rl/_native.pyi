"""Type stubs of the Rust extension module ``blimp_rl._native``."""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
HOLD_SECONDS: float
HOLD_START_M: float
DEFAULT_CACHE_DIR: str

def default_config_toml() -> str: ...
def default_control_period_s() -> float: ...
def check_config(path: Optional[str] = None, json: Optional[str] = None) -> str: ...
def pd2t2_hold(
    seed: int,
    seconds: float = 180.0,
    start_m: float = 0.5,
    path: Optional[str] = None,
    json: Optional[str] = None,
) -> Dict[str, Any]: ...
def experiment_names() -> List[str]: ...
def run_experiment(
    name: str,
    out: str,
    *,
    runs: int = 10,
    seed: int = 0,
    seconds: Optional[float] = None,
    shard: Optional[Tuple[int, int]] = None,
    config: Optional[str] = None,
    learner: Optional[str] = None,
    fig2_refit_every: int = 2000,
    cache: str | None = None,
    jobs: Optional[int] = None,
    dpi: int = 100,
    config_as: Optional[str] = None,
    learner_as: Optional[str] = None,
) -> List[Tuple[str, str, float]]: ...
def merge_experiments(
    shard_dirs: List[str],
    out: str,
    *,
    cache: str | None = None,
    jobs: Optional[int] = None,
    dpi: int = 100,
) -> List[Tuple[str, str, float]]: ...

class GaussianProcess:
    @staticmethod
    def fitted(
        x: npt.NDArray[np.float64],
        y: npt.NDArray[np.float64],
        signal_variance: float,
        length_scales: List[float],
        noise_variance: float,
        optimise: bool,
        signal_bounds: Tuple[float, float],
        length_scale_bounds: Tuple[float, float],
        noise_bounds: Tuple[float, float],
        mean: str,
        max_iterations: int,
    ) -> "GaussianProcess": ...
    def predict(
        self, x: npt.NDArray[np.float64]
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def log_marginal_likelihood(self) -> float: ...
    def add(self, x: List[float], y: float) -> int: ...
    def remove(self, index: int) -> None: ...
    @property
    def n_samples(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def signal_variance(self) -> float: ...
    @property
    def length_scales(self) -> List[float]: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def prior_mean(self) -> float: ...
    @property
    def inputs(self) -> List[float]: ...
    @property
    def targets(self) -> List[float]: ...
    @property
    def last_fit(self) -> Optional[Tuple[str, int, float]]: ...

class Period:
    t_s: float
    offset_m: float
    velocity_mps: float
    estimate_ok: bool
    reading_age_s: float
    true_height_m: float
    true_velocity_mps: float
    collisions: int
    command: float
    terminated: bool

class Simulation:
    def __init__(
        self,
        path: Optional[str] = None,
        json: Optional[str] = None,
        start_height_m: Optional[float] = None,
    ) -> None: ...
    def reset(self, seed: int) -> Period: ...
    def step(self, command: float) -> Period: ...
    def filter_stats(self) -> Dict[str, int]: ...
    def hold_summary(self) -> Dict[str, Any]: ...
    @property
    def control_period_s(self) -> float: ...
    @property
    def target_m(self) -> float: ...
    @property
    def height_range_m(self) -> Tuple[float, float]: ...
    def config_toml(self) -> str: ...

class Learner:
    def __init__(self, seed: int, path: Optional[str] = None, json: Optional[str] = None) -> None: ...
    @staticmethod
    def load(path: str) -> "Learner": ...
    def save(self, path: str) -> None: ...
    def reset(self) -> None: ...
    def interrupt(self) -> None: ...
    def act(self, t_s: float, d_m: float, v_mps: float, reading_age_s: float) -> Tuple[float, float, bool]: ...
    def greedy(self, d_m: float, v_mps: float) -> float: ...
    def policy_grid(
        self, d_values: npt.NDArray[np.float64], v_values: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]: ...
    def freeze(self) -> None: ...
    @property
    def learning(self) -> bool: ...
    @property
    def samples(self) -> int: ...
    @property
    def returns(self) -> int: ...
    @property
    def control_period_s(self) -> float: ...
def fly(
    link: str,
    *,
    controller: str = "learner",
    seconds: float = 300.0,
    hold_seconds: float = 0.0,
    checkpoint_every: float = 30.0,
    link_timeout: float = 1.0,
    speed: float = 1.0,
    seed: int = 0,
    resume: Optional[str] = None,
    out: Optional[str] = None,
    force: bool = False,
    key_file: Optional[str] = None,
    insecure: bool = False,
    path: Optional[str] = None,
    json: Optional[str] = None,
    cache: str | None = None,
    dpi: int = 100,
) -> Tuple[str, List[str]]: ...
