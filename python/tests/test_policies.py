import numpy as np
import pytest

import stablerl


def test_policies_by_name_spec_and_params():
    m = stablerl.make_model("lu_kumar")
    p = stablerl.make_policy(m, "sparse-sampling(C=2)", params={"H": 3})
    assert p.name == "sparse-sampling"
    assert p.params["C"] == "2" and p.params["H"] == "3"
    action, info = p.decide([3, 1, 0, 2], seed=4, replication=0, step=7)
    assert 0 <= action < m.num_actions and info["samples"] > 0
    assert p.decide([3, 1, 0, 2], seed=4, replication=0, step=7)[0] == action
    assert stablerl.make_policy(m, "priority:4,2,3,1").name == "priority:4,2,3,1"
    assert p.samples_per_decision >= info["samples"]
    with pytest.raises(stablerl.Error) as e:
        stablerl.make_policy(m, "shortest-queue")
    assert "maxweight" in e.value.allowed
    with pytest.raises(stablerl.Error):
        stablerl.make_policy(m, "sparse-sampling(C=1e9,H=1e9)")  # the cost guard
    with pytest.raises(stablerl.Error):
        stablerl.make_policy(stablerl.make_model("random_walk"), "cmu")  # a capability


def test_a_model_may_be_named_where_an_object_is_taken():
    p = stablerl.make_policy("two_queue(lambda=[0.7,0.155])", "cmu")
    assert p.model.params["lambda"] == "0.7,0.155"
    assert stablerl.solve("two_queue", 5)["value"].shape == (6, 6)
    assert stablerl.make_oracle("lu_kumar", "vanilla").kind == "vanilla"


def test_oracles_show_what_the_planner_sees():
    m = stablerl.make_model("two_queue", params={"reward": "linear"})
    o = stablerl.make_oracle(m, "grid", params={"C": 20, "H": 6})
    est = o.q_values([6, 0], seed=1)
    assert est["q"].shape == (2,)
    assert est["q"][0] > est["q"][1]  # serving the only nonempty queue is better
    assert est["samples"] > 0 and est["distinct_states"] > 0


def test_solve_returns_value_tables_indexed_by_state():
    m = stablerl.make_model("two_queue", params={"reward": "linear", "cost": [1, 2],
                                                 "mu": [0.9, 0.6]})
    sol = stablerl.solve(m, 20, average=True)
    assert sol["policy"].shape == (21, 21)
    assert sol["q"].shape == (21, 21, 2)
    # The c-mu rule (c mu = 0.9 vs 1.2) is optimal: serve queue 2 whenever it holds a job
    # (away from the cap, where the truncated chain loses arrivals).
    assert np.all(sol["policy"][:13, 1:13] == 1)
    assert np.all(sol["policy"][1:13, 0] == 0)
    assert sol["gain"] < 0
    assert sol["gain_lower"] <= sol["gain"] <= sol["gain_upper"]
    assert sol["gain_upper"] - sol["gain_lower"] <= 1e-9 * abs(sol["gain"])
    d = stablerl.solve(m, 10, gamma=0.9)
    # The tolerance is relative to max |V|.
    assert d["value"].shape == (11, 11)
    assert 0 < d["error_bound"] < 1e-10 * np.abs(d["value"]).max()
    # A lost job costs something: the charged optimum is lower, most at the cap.
    c = stablerl.solve(m, 10, gamma=0.9, lost_jobs="charge")
    assert np.all(c["value"] <= d["value"] + 1e-9)
    assert c["value"][10, 10] < d["value"][10, 10] - 1
    with pytest.raises(stablerl.Error, match="lost_jobs"):
        stablerl.solve(m, 10, lost_jobs="sometimes")


def test_a_python_callable_is_a_policy_and_gets_the_diagnostics():
    m = stablerl.make_model("lu_kumar")
    servers = m.queueing["service_rates"]

    def longest_per_station(q):
        # Station 1 serves classes 1, 4; station 2 classes 2, 3.
        s1 = 0 if q[0] >= q[3] else 3
        s2 = 1 if q[1] >= q[2] else 2
        names = m.action_names
        want = "s1:k%d,s2:k%d" % (s1 + 1, s2 + 1)
        return names.index(want)

    assert servers.shape == (2, 4)
    p = stablerl.make_policy(m, longest_per_station)
    sim = stablerl.simulate(p, steps=4000, reps=2, seed=3, threads=2)
    assert sim.states.shape == (2, 4000, 4)
    assert sim.stability is not None
    bad = stablerl.make_policy(m, lambda q: 99)
    with pytest.raises(stablerl.Error):
        stablerl.simulate(bad, steps=10, reps=1)


def test_a_saved_policy_loads_back_and_acts_the_same(tmp_path):
    m = stablerl.make_model("criss_cross_bh")
    p = stablerl.make_policy(m, "planner", params={
        "rounds": 2, "population": 6, "train_steps": 2000, "restarts": 1,
        "validation_steps": 4000})
    path = str(tmp_path / "trained.toml")
    p.save(path)
    q = stablerl.load_policy(m, path)
    a = stablerl.simulate(p, steps=500, reps=2, seed=3)
    b = stablerl.simulate(q, steps=500, reps=2, seed=3)
    np.testing.assert_array_equal(a.states, b.states)
    with pytest.raises(stablerl.Error) as e:
        stablerl.load_policy("criss_cross_bl", path)
    assert "trained for criss_cross_bh" in e.value.allowed
    with pytest.raises(stablerl.Error):
        stablerl.make_policy(m, "maxweight").save(path)


def test_the_cost_guard_holds_in_python_too():
    m = stablerl.make_model("two_queue")
    # NaN switched the guard off; C=1000, H=10 asked 1e33 samples of one call.
    with pytest.raises(stablerl.Error) as e:
        stablerl.make_policy(m, "sparse-sampling", budget=float("nan"))
    assert e.value.field == "budget"
    with pytest.raises(stablerl.Error) as e:
        stablerl.make_oracle(m, "vanilla", params={"C": 1000, "H": 10})
    assert e.value.field == "budget"
    with pytest.raises(stablerl.Error):
        stablerl.make_oracle(m, "vanilla", params={"C": 1e9, "H": 1e9})
    assert stablerl.make_oracle(m, "vanilla", params={"C": 2, "H": 2}).q_values([1, 1])["samples"] > 0
