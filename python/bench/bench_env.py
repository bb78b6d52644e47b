"""Speed of stablerl's environments from Python next to the C++ floor, in the same process, on
this thread's CPU clock (pin to one core for a comparison: taskset -c 0).

    PYTHONPATH=build/python taskset -c 0 /usr/bin/python3 python/bench/bench_env.py
"""

import time

import numpy as np

import stablerl
from stablerl import _core


def cpu():
    return time.thread_time()


def main():
    model = stablerl.make_model("two_queue")
    n, rounds = 1024, 5
    env = stablerl.VectorEnv(model, n, seed=1)
    env.reset(seed=1)
    actions = np.zeros(n, dtype=np.int64)
    single = stablerl.Env(model, seed=1)
    single.reset(seed=1)
    vec, vec_floor, one, one_floor = [], [], [], []
    for _ in range(rounds):  # interleaved: each measurement next to its floor
        start = cpu()
        for _ in range(1000):
            env.step(actions)
        vec.append((cpu() - start) / (1000 * n))
        vec_floor.append(_core._time_vector_env(model, n, 1000))
        start = cpu()
        for _ in range(100000):
            single.step(0)
        one.append((cpu() - start) / 100000)
        one_floor.append(_core._time_env(model, 100000))
    best = min
    print("VectorEnv two_queue, %d envs: %.3g env-steps/s from Python, %.3g in C++ alone "
          "(%.2fx)" % (n, 1 / best(vec), 1 / best(vec_floor), best(vec) / best(vec_floor)))
    print("Env.step two_queue: %.3g us from Python, %.3g us in C++ alone (overhead %.3g us)" %
          (best(one) * 1e6, best(one_floor) * 1e6, (best(one) - best(one_floor)) * 1e6))


if __name__ == "__main__":
    main()
