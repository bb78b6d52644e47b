"""Tabular Q-learning in pure Python on stablerl's VectorEnv: a learning loop over many
environments stepped in C++. The table covers queue lengths up to CAP; outside it the agent
falls back to serving the longest queue (a table cannot hold an unbounded state space, the
paper's point about such learners).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/q_learning.py [STEPS]
"""

import sys

import numpy as np

import stablerl

CAP = 20


def main(steps):
    model = stablerl.make_model("two_queue", params={"lambda": [0.5, 0.3], "reward": "linear"})
    n = 256
    env = stablerl.VectorEnv(model, n, seed=1)
    obs, _ = env.reset(seed=1)
    q = np.zeros((CAP + 1, CAP + 1, model.num_actions))
    rng = np.random.default_rng(1)
    gamma, alpha, eps = 0.95, 0.1, 0.1
    costs = []
    for t in range(steps):
        inside = np.all(obs <= CAP, axis=1)
        clipped = np.minimum(obs, CAP)
        greedy = np.argmax(q[clipped[:, 0], clipped[:, 1]], axis=1)
        explore = rng.random(n) < eps
        actions = np.where(explore, rng.integers(model.num_actions, size=n), greedy)
        actions = np.where(inside, actions, np.argmax(obs, axis=1))
        nxt, rewards, _, _, _ = env.step(actions)
        cn = np.minimum(nxt, CAP)
        target = rewards + gamma * q[cn[:, 0], cn[:, 1]].max(axis=1)
        idx = (clipped[inside, 0], clipped[inside, 1], actions[inside])
        q[idx] += alpha * (target[inside] - q[idx])
        costs.append(-rewards.mean())
        obs = nxt
    tail = np.mean(costs[len(costs) // 2:])
    learned = np.argmax(q, axis=2)
    print("average holding cost over the second half: %.4g jobs" % tail)
    print("learned action at (3, 3): serve queue %d; at (0, 5): serve queue %d"
          % (learned[3, 3] + 1, learned[0, 5] + 1))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4000)
