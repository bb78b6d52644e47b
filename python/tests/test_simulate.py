import math
import json

import numpy as np
import pytest

import stablerl


def test_simulate_returns_arrays_and_typed_diagnostics():
    m = stablerl.make_model("two_queue", params={"lambda": [0.7, 0.155]})
    sim = stablerl.simulate(stablerl.make_policy(m, "longest-queue"), steps=200000, reps=4,
                            seed=1, every=100)
    assert sim.states.shape == (4, 2000, 2)
    assert sim.t[0, :3].tolist() == [0, 100, 200]
    agg = sim.aggregate
    assert agg.replications == 4 and agg.decisions == 800000
    st = sim.stability
    assert st.verdict == "stable"
    assert st.tail[0].p >= st.tail[-1].p
    assert st.growth.slope_lo <= st.growth.slope <= st.growth.slope_hi
    assert sim.interrupted is False


def test_threads_do_not_change_results():
    m = stablerl.make_model("lu_kumar")
    p = stablerl.make_policy(m, "grid-sparse-sampling(C=3,H=4)")
    a = stablerl.simulate(p, steps=300, reps=3, seed=2, threads=1)
    b = stablerl.simulate(p, steps=300, reps=3, seed=2, threads=2)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.samples, b.samples)


def test_run_by_names_matches_the_command_and_records_a_summary():
    r = stablerl.run("lu_kumar", "maxweight", run_params={"steps": 500, "reps": 2, "seed": 3})
    summary = json.loads(r.summary_json)
    assert summary["policy"]["name"] == "maxweight"
    assert summary["results"]["decisions"] == 1000
    try:
        stablerl.run("two_queue", "sparse-sampling", policy_params={"C": 20, "H": 10})
    except stablerl.Error as e:
        assert e.field == "budget"
    else:
        raise AssertionError("the cost guard did not refuse")


def test_control_variates_give_the_exact_average_of_a_static_priority():
    # Two queues, priority to queue 2: the relative value lies in the span of the control
    # variates' features, so every replication's controlled mean is the exact average (the
    # C++ test Simulate.ControlVariatesGiveTheExactAverageWhereTheRelativeValueIsInTheirSpan
    # checks it against relative value iteration); the plain means scatter around it.
    m = stablerl.make_model("two_queue", params={"lambda": [0.25, 0.15], "mu": [0.6, 0.5],
                                                 "cost": [1, 3], "reward": "linear"})
    p = stablerl.make_policy(m, "priority:2,1")
    sim = stablerl.simulate(p, steps=20000, reps=4, warmup=1000, every=0, control_variates=True)
    agg = sim.aggregate
    assert agg.mean_reward_controlled.se < 1e-7
    assert agg.mean_reward.se > 1e-3
    assert abs(agg.mean_reward.mean - agg.mean_reward_controlled.mean) < 5 * agg.mean_reward.se
    plain = stablerl.simulate(p, steps=2000, reps=2, every=0)
    assert math.isnan(plain.aggregate.mean_reward_controlled.mean)


def test_initial_states_and_threads_have_the_cli_guards():
    # One cap on initial states everywhere: 1e300 jobs used to be observed as -2**63.
    m = stablerl.make_model("two_queue")
    p = stablerl.make_policy(m, "longest-queue")
    with pytest.raises(stablerl.Error) as e:
        stablerl.simulate(p, steps=10, reps=1, init=[1e300, 0])
    assert e.value.field == "init"
    env = stablerl.Env("two_queue")
    with pytest.raises(stablerl.Error):
        env.reset(options={"init": [1e300, 0]})
    obs, _ = env.reset(options={"init": [1e15, 0]})
    assert obs[0] == 10**15
    # threads=100000 crashed inside oneTBB; the CLI's 0..1024 applies here too.
    with pytest.raises(stablerl.Error) as e:
        stablerl.simulate(p, steps=10, reps=1, threads=100000)
    assert e.value.field == "threads"
