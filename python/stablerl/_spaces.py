"""Observation and action spaces with Gymnasium's attribute names, for when gymnasium is not
installed (Debian 12 does not package it). With gymnasium importable, the environments use
gymnasium's own spaces instead."""

import numpy as np


class Discrete:
    """The actions {0, ..., n - 1}."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.shape = ()
        self.dtype = np.dtype(np.int64)
        self.start = 0
        self._rng = np.random.default_rng(seed)

    def sample(self):
        """A uniformly random action."""
        return int(self._rng.integers(self.n))

    def contains(self, x):
        try:
            v = int(x)
        except (TypeError, ValueError):
            return False
        return v == x and 0 <= v < self.n

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)

    def __contains__(self, x):
        return self.contains(x)

    def __repr__(self):
        return f"Discrete({self.n})"


class Box:
    """Arrays of `shape` with entries in [low, high] (high may be +inf: queues are unbounded)."""

    def __init__(self, low, high, shape, dtype, seed=None):
        self.shape = tuple(shape)
        self.dtype = np.dtype(dtype)
        self.low = np.full(self.shape, low, dtype=np.float64)
        self.high = np.full(self.shape, high, dtype=np.float64)
        self._rng = np.random.default_rng(seed)

    def sample(self):
        """A random point: uniform where bounded, exponential above a finite low otherwise."""
        bounded = np.isfinite(self.high)
        x = np.where(bounded, self._rng.uniform(self.low, np.where(bounded, self.high, 0)),
                     self.low + self._rng.exponential(10.0, self.shape))
        if np.issubdtype(self.dtype, np.integer):
            x = np.floor(x)
        return x.astype(self.dtype)

    def contains(self, x):
        a = np.asarray(x)
        if a.shape != self.shape:
            return False
        if np.issubdtype(self.dtype, np.integer) and not np.all(np.floor(a) == a):
            return False
        return bool(np.all(a >= self.low) and np.all(a <= self.high))

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)

    def __contains__(self, x):
        return self.contains(x)

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"
