"""Type stubs for stablerl (the compiled core and the Gymnasium-protocol environments)."""

from typing import Any, Callable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Params = Optional[Mapping[str, Union[str, int, float, bool, Sequence[float]]]]
StateLike = Union[Sequence[float], npt.NDArray[Any]]

class Error(ValueError):
    """Bad input: the field, the value given and what is allowed."""

    field: str
    value: str
    allowed: str

class Rng:
    """A keyed random stream (PCG64)."""

    def __init__(self, seed: int, replication: int = 0, step: int = 0,
                 task: Union[str, int] = "test") -> None: ...
    def uniform(self) -> float: ...
    def below(self, n: int) -> int: ...
    def next_u64(self) -> int: ...

class Model:
    """A generative model of a system."""

    @property
    def name(self) -> str: ...
    @property
    def params(self) -> dict[str, str]: ...
    @property
    def dim(self) -> int: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def action_names(self) -> list[str]: ...
    @property
    def reward_bounds(self) -> Tuple[float, float]: ...
    @property
    def integer_states(self) -> bool: ...
    @property
    def initial_state(self) -> npt.NDArray[Any]: ...
    @property
    def has_transitions(self) -> bool: ...
    @property
    def queueing(self) -> Optional[dict[str, Any]]: ...
    def sample(self, states: npt.ArrayLike, actions: npt.ArrayLike,
               rng: Union[Rng, int]) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Next states and rewards of each (state, action) pair, drawn from `rng` in order."""
    def transitions(self, state: StateLike, action: int
                    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float]:
        """(probabilities, next_states, reward) of the exact next-state distribution."""
    def loads(self) -> Optional[dict[str, Any]]:
        """Traffic equations: effective arrival rates, server loads, flexible classes."""

class Policy:
    """A policy bound to a model."""

    @property
    def name(self) -> str: ...
    @property
    def params(self) -> dict[str, str]: ...
    @property
    def model(self) -> Model: ...
    @property
    def samples_per_decision(self) -> float: ...
    def decide(self, state: StateLike, seed: int = 1, replication: int = 0,
               step: int = 0) -> Tuple[int, dict[str, int]]:
        """(action, {samples, states}) at `state`, on the run's streams at that step."""
    def save(self, path: str) -> None:
        """Writes a quadratic, policy-search or planner policy; load_policy reads it back."""

class Oracle:
    """A Monte Carlo oracle."""

    @property
    def kind(self) -> str: ...
    @property
    def params(self) -> dict[str, str]: ...
    def q_values(self, state: StateLike, seed: int = 1, replication: int = 0,
                 step: int = 0) -> dict[str, Any]:
        """{q, samples, distinct_states, nodes} at `state`."""

class MeanSe:
    mean: float
    se: float

class Aggregate:
    replications: int
    time_avg_l1: MeanSe
    final_l1: MeanSe
    mean_reward: MeanSe
    max_l1: float
    frac_above: list[MeanSe]
    samples_per_decision: float
    states_per_decision: float
    decisions_per_second: float
    decisions: int
    policy_section: str
    policy_figures: list[Tuple[str, MeanSe]]

class TailPoint:
    b: float
    p: float
    lo: float
    hi: float
    se: float

class ReturnTimes:
    b: float
    excursions: int
    never_returned: int
    mean: float
    median: float
    q90: float
    q99: float
    max: float

class DriftBin:
    lo: float
    hi: float
    mean_level: float
    count: float
    drift: float
    se: float

class Growth:
    slope: float
    slope_lo: float
    slope_hi: float
    mean_level: float
    rise_over_window: float
    rise_threshold: float
    step_scale: float
    method: str

class Envelope:
    max_norm_over_log2t: float
    at_t: int

class StabilityReport:
    verdict: str
    reason: str
    steps: int
    replications: int
    tail: list[TailPoint]
    return_times: list[ReturnTimes]
    drift: list[DriftBin]
    growth: Growth
    envelope: Envelope

class Simulation:
    """What a simulation produced: kept rows as arrays, typed summaries."""

    @property
    def states(self) -> npt.NDArray[Any]: ...
    @property
    def t(self) -> npt.NDArray[np.uint64]: ...
    @property
    def actions(self) -> npt.NDArray[np.int64]: ...
    @property
    def rewards(self) -> npt.NDArray[np.float64]: ...
    @property
    def samples(self) -> npt.NDArray[np.uint64]: ...
    aggregate: Aggregate
    stability: Optional[StabilityReport]
    @property
    def interrupted(self) -> bool: ...
    summary_json: str

class Discrete:
    n: int
    shape: Tuple[()]
    dtype: np.dtype[Any]
    def __init__(self, n: int, seed: Optional[int] = None) -> None: ...
    def sample(self) -> int: ...
    def contains(self, x: Any) -> bool: ...

class Box:
    shape: Tuple[int, ...]
    dtype: np.dtype[Any]
    low: npt.NDArray[np.float64]
    high: npt.NDArray[np.float64]
    def __init__(self, low: float, high: float, shape: Sequence[int], dtype: Any,
                 seed: Optional[int] = None) -> None: ...
    def sample(self) -> npt.NDArray[Any]: ...
    def contains(self, x: Any) -> bool: ...

class Env:
    """One environment with the Gymnasium API (terminated is always False)."""

    model: Model
    observation_space: Any
    action_space: Any
    def __init__(self, model: Union[str, Model], params: Params = None,
                 horizon: Optional[int] = None, seed: int = 0) -> None: ...
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
              ) -> Tuple[npt.NDArray[Any], dict[str, Any]]: ...
    def step(self, action: int
             ) -> Tuple[npt.NDArray[Any], float, bool, bool, dict[str, Any]]: ...
    def close(self) -> None: ...

class VectorEnv:
    """num_envs environments stepped in one C++ call (next-step autoreset)."""

    model: Model
    num_envs: int
    observation_space: Any
    action_space: Any
    single_observation_space: Any
    single_action_space: Any
    def __init__(self, model: Union[str, Model], num_envs: int, params: Params = None,
                 horizon: Optional[int] = None, seed: int = 0) -> None: ...
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
              ) -> Tuple[npt.NDArray[Any], dict[str, Any]]: ...
    def step(self, actions: npt.ArrayLike) -> Tuple[npt.NDArray[Any], npt.NDArray[np.float64],
                                                    npt.NDArray[np.bool_], npt.NDArray[np.bool_],
                                                    dict[str, Any]]: ...
    def close(self) -> None: ...

def make_model(name: str, params: Params = None) -> Model: ...
def load_network(path: str, params: Params = None) -> Model: ...
def make_policy(model: Union[Model, str], spec: Union[str, Callable[[npt.NDArray[Any]], int]],
                params: Params = None, budget: float = 1e8) -> Policy: ...
def load_policy(model: Union[Model, str], path: str) -> Policy: ...
def make_oracle(model: Union[Model, str], spec: str, params: Params = None,
                budget: float = 1e8) -> Oracle: ...
def solve(model: Union[Model, str], cap: int, gamma: float = 0.9,
          average: bool = False, lost_jobs: str = "block") -> dict[str, Any]: ...
def simulate(policy: Policy, steps: int = 1000, reps: int = 4, seed: int = 1, threads: int = 0,
             every: int = 1, levels: Sequence[float] = (10, 20, 50),
             init: Optional[StateLike] = None) -> Simulation: ...
def run(model: str, policy: str, model_params: Params = None, policy_params: Params = None,
        run_params: Params = None) -> Simulation: ...
def model_names() -> list[str]: ...
def policy_names() -> list[str]: ...
def oracle_names() -> list[str]: ...
def network_names() -> list[str]: ...
def describe(kind: str) -> dict[str, Any]: ...
