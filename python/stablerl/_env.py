"""Gymnasium-protocol environments over stablerl's models, stepped in C++.

The task never ends: ``terminated`` is always False; an episode is truncated after ``horizon``
steps (None: never). Environment i at step t of its episode e draws its transition from the
stream (seed, i + e * num_envs, t, environment) that `stablerl run` uses for replication
i + e * num_envs, so the first episode replays `stablerl run` with the same seed exactly.
"""

import numpy as np

from . import _core
from ._spaces import Box, Discrete

try:  # gymnasium is optional: subclass it and use its spaces when it is there
    import gymnasium as _gym

    _EnvBase = _gym.Env
    _VectorBase = getattr(getattr(_gym, "vector", None), "VectorEnv", object)
except ImportError:  # pragma: no cover - exercised where gymnasium is absent
    _gym = None
    _EnvBase = object
    _VectorBase = object


def _model_of(model, params):
    if isinstance(model, _core.Model):
        if params:
            raise _core.Error("params: a model object carries its parameters; pass a name to set them")
        return model
    return _core.make_model(str(model), params=params)


def _spaces_of(model, batch=None):
    dtype = np.int64 if model.integer_states else np.float64
    shape = (model.dim,) if batch is None else (batch, model.dim)
    if _gym is not None:
        obs = _gym.spaces.Box(0, np.inf, shape, dtype)
        act = _gym.spaces.Discrete(model.num_actions)
    else:
        obs = Box(0, np.inf, shape, dtype)
        act = Discrete(model.num_actions)
    return obs, act


def _horizon(horizon):
    if horizon is None:
        return 0
    h = int(horizon)
    if h < 1 or h != horizon:
        raise _core.Error("horizon: got '%s', allowed: None or an integer >= 1" % horizon)
    return h


class Env(_EnvBase):
    """One environment: ``Env("two_queue", params={"lambda": [0.7, 0.155]}, horizon=1000)``.

    ``reset(seed=None, options=None) -> (obs, info)``; ``options={"init": [...]}`` starts from a
    given state. ``step(action) -> (obs, reward, terminated, truncated, info)``; observations are
    int64 queue lengths (float64 for continuous models); ``info`` holds the step ``t`` and, for
    queueing models, ``served``: the class (0-based) each server worked on, -1 when idle.
    """

    metadata = {"render_modes": []}

    def __init__(self, model, params=None, horizon=None, seed=0):
        self.model = _model_of(model, params)
        self._core = _core._EnvCore(self.model, int(seed), _horizon(horizon))
        self.observation_space, self.action_space = _spaces_of(self.model)
        self.horizon = horizon

    def reset(self, *, seed=None, options=None):
        init = None
        if options:
            unknown = set(options) - {"init"}
            if unknown:
                raise _core.Error("options: got '%s', allowed: {'init': state}" % sorted(unknown))
            init = options.get("init")
        obs = self._core.reset(seed, init)
        return obs, {"t": 0}

    def step(self, action):
        obs, reward, truncated, served = self._core.step(int(action))
        return obs, reward, False, truncated, {"t": self._core.t, "served": served}

    def close(self):
        pass


class VectorEnv(_VectorBase):
    """``num_envs`` environments stepped in one C++ call with the GIL released.

    ``step(actions)`` takes an int array of shape (num_envs,) and returns (obs, rewards,
    terminated, truncated, infos) with obs of shape (num_envs, dim). A truncated environment is
    reset on the step after (Gymnasium 1.x's next-step autoreset): that step ignores its
    action, returns the initial state and reward 0.
    """

    metadata = {"autoreset_mode": "NextStep"}

    def __init__(self, model, num_envs, params=None, horizon=None, seed=0):
        self.model = _model_of(model, params)
        self.num_envs = int(num_envs)
        self._core = _core._VectorEnvCore(self.model, self.num_envs, int(seed), _horizon(horizon))
        self.single_observation_space, self.single_action_space = _spaces_of(self.model)
        self.observation_space, _ = _spaces_of(self.model, self.num_envs)
        if _gym is not None:
            self.action_space = _gym.spaces.MultiDiscrete([self.model.num_actions] * self.num_envs)
            try:
                self.metadata = {"autoreset_mode": _gym.vector.AutoresetMode.NEXT_STEP}
            except AttributeError:
                pass
        else:
            self.action_space = Box(0, self.model.num_actions - 1, (self.num_envs,), np.int64)
        self._terminated = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if options:
            raise _core.Error("options: got '%s', allowed: none for VectorEnv" % sorted(options))
        return self._core.reset(seed), {}

    def step(self, actions):
        obs, rewards, truncated = self._core.step(actions)
        return obs, rewards, self._terminated, truncated, {}

    def close(self):
        pass
