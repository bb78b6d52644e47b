import csv
import subprocess

import numpy as np
import pytest

import stablerl


def test_env_follows_the_gymnasium_protocol():
    env = stablerl.Env("two_queue", params={"lambda": [0.7, 0.155]}, horizon=3)
    obs, info = env.reset(seed=5)
    assert obs.dtype == np.int64 and obs.shape == (2,) and info == {"t": 0}
    assert env.observation_space.shape == (2,)
    assert env.observation_space.contains(obs)
    assert env.action_space.n == 2 and env.action_space.contains(1)
    assert not env.action_space.contains(2)
    assert env.action_space.contains(env.action_space.sample())
    for t in range(3):
        obs, reward, terminated, truncated, info = env.step(0)
        assert info["served"] == (0,) and info["t"] == t + 1
        assert terminated is False
        assert truncated == (t == 2)
        assert 0 < reward <= 1
    with pytest.raises(stablerl.Error):
        env.step(0)  # truncated: reset first
    obs, _ = env.reset(options={"init": [10, 4]})
    np.testing.assert_array_equal(obs, [10, 4])
    with pytest.raises(stablerl.Error):
        env.reset(options={"init": [1, 2, 3]})
    with pytest.raises(stablerl.Error):
        env.reset(options={"colour": 1})
    with pytest.raises(stablerl.Error):
        stablerl.Env("two_queue", horizon=0)


def test_continuous_models_observe_float64():
    env = stablerl.Env("workload")
    obs, _ = env.reset(seed=1)
    assert obs.dtype == np.float64
    obs, *_ = env.step(1)
    assert np.all(obs >= 0)


def test_vector_env_steps_everything_and_autoresets_on_the_next_step():
    v = stablerl.VectorEnv("two_queue", 8, horizon=4, seed=2)
    obs, _ = v.reset(seed=2)
    assert obs.shape == (8, 2) and obs.dtype == np.int64
    acts = np.zeros(8, dtype=np.int64)
    for t in range(4):
        obs, rewards, terminated, truncated, _ = v.step(acts)
        assert not terminated.any()
        assert truncated.all() == (t == 3)
    obs, rewards, _, truncated, _ = v.step(acts)  # the reset step
    assert np.all(obs == 0) and np.all(rewards == 0) and not truncated.any()
    with pytest.raises(stablerl.Error):
        v.step(np.zeros(7, dtype=np.int64))
    with pytest.raises(stablerl.Error):
        v.step(np.full(8, 5))


def test_same_seed_same_trajectories_as_stablerl_run(tmp_path, stablerl_bin):
    # Environment i's first episode is replication i of `stablerl run`: the same transitions
    # (stream seed, i, t) and, deciding with the policy object on the same streams, the same
    # actions, step by step.
    seed, reps, steps = 11, 3, 300
    out = tmp_path / "run"
    subprocess.run([stablerl_bin, "run", "--model", "two_queue", "--lambda", "0.6,0.25",
                    "--policy", "longest-queue", "--steps", str(steps), "--reps", str(reps),
                    "--seed", str(seed), "--every", "1", "--quiet", "--out", str(out)],
                   check=True)
    with open(out / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    model = stablerl.make_model("two_queue", params={"lambda": [0.6, 0.25]})
    policy = stablerl.make_policy(model, "longest-queue")
    v = stablerl.VectorEnv(model, reps, seed=seed)
    obs, _ = v.reset(seed=seed)
    for t in range(steps):
        actions = np.array([policy.decide(obs[i], seed=seed, replication=i, step=t)[0]
                            for i in range(reps)])
        for i in range(reps):
            row = rows[i * steps + t]
            assert (int(row["t"]), int(row["rep"])) == (t, i)
            assert [int(row["q1"]), int(row["q2"])] == list(obs[i])
            assert int(row["action"]) == actions[i]
        obs, *_ = v.step(actions)
    # And the object-level simulate gives the same rows as run() by names.
    sim = stablerl.simulate(policy, steps=steps, reps=reps, seed=seed)
    by_name = stablerl.run("two_queue(lambda=[0.6,0.25])", "longest-queue",
                           run_params={"steps": steps, "reps": reps, "seed": seed})
    np.testing.assert_array_equal(sim.states, by_name.states)
    np.testing.assert_array_equal(sim.actions, by_name.actions)
    assert sim.states[0, 5].tolist() == [int(rows[5]["q1"]), int(rows[5]["q2"])]
