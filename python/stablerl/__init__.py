"""stablerl: stable reinforcement learning and online control of queueing networks.

The C++ core (``stablerl._core``) holds the models, policies, oracles and runs; this package
adds the Gymnasium-protocol environments. Every parameter is checked by the C++ registries, and
bad input raises :class:`stablerl.Error` (a ``ValueError``) with ``field``, ``value`` and
``allowed``.

    >>> import stablerl
    >>> m = stablerl.make_model("lu_kumar", params={"reward": "linear"})
    >>> p = stablerl.make_policy(m, "maxweight")
    >>> sim = stablerl.simulate(p, steps=20000, reps=4, seed=1)
    >>> sim.stability.verdict
    'stable'
"""

from ._core import (  # noqa: F401
    Aggregate,
    DriftBin,
    Envelope,
    Error,
    Growth,
    MeanSe,
    Model,
    Oracle,
    Policy,
    ReturnTimes,
    Rng,
    Simulation,
    StabilityReport,
    TailPoint,
    __version__,
    describe,
    load_network,
    load_policy,
    make_model,
    make_oracle,
    make_policy,
    model_names,
    network_names,
    oracle_names,
    policy_names,
    run,
    simulate,
    solve,
)
from ._env import Env, VectorEnv  # noqa: F401
from ._spaces import Box, Discrete  # noqa: F401

__all__ = [
    "Aggregate", "Box", "Discrete", "DriftBin", "Env", "Envelope", "Error", "Growth", "MeanSe",
    "Model", "Oracle", "Policy", "ReturnTimes", "Rng", "Simulation", "StabilityReport",
    "TailPoint", "VectorEnv", "describe", "load_network", "load_policy", "make_model", "make_oracle",
    "make_policy", "model_names", "network_names", "oracle_names", "policy_names", "run",
    "simulate", "solve",
]
