import json

import numpy as np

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
