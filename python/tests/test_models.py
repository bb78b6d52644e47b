import numpy as np
import pytest

import stablerl


def test_models_by_name_with_keyword_parameters():
    m = stablerl.make_model("two_queue", params={"lambda": [0.7, 0.155], "reward": "linear"})
    assert m.name == "two_queue"
    assert m.params["lambda"] == "0.7,0.155"
    assert m.dim == 2 and m.num_actions == 2
    assert m.action_names == ["serve1", "serve2"]
    assert m.reward_bounds == (-np.inf, 0.0)
    assert m.integer_states
    assert m.initial_state.dtype == np.int64
    spec = stablerl.make_model("two_queue(lambda=[0.7,0.155])")
    assert spec.params == stablerl.make_model("two_queue", params={"lambda": [0.7, 0.155]}).params


def test_registries_list_every_name():
    assert "lu_kumar" in stablerl.model_names()
    assert {"maxweight", "sparse-sampling", "value-iteration"} <= set(stablerl.policy_names())
    assert stablerl.oracle_names() == ["vanilla", "grid"]
    assert "criss_cross_bh" in stablerl.network_names()
    d = stablerl.describe("policies")["sparse-sampling"]
    assert {p["name"] for p in d["params"]} >= {"C", "H", "gamma", "tau"}


def test_networks_from_a_file(tmp_path):
    f = tmp_path / "pair.toml"
    f.write_text('name = "pair"\n[[class]]\nlambda = 0.2\nnext = 2\n[[class]]\n'
                 '[[server]]\nmu = [0.5, 0.5]\n')
    m = stablerl.load_network(str(f), params={"reward": "linear"})
    assert m.dim == 2
    loads = m.loads()
    assert loads["arrival"] == pytest.approx([0.2, 0.2])
    assert loads["load"] == pytest.approx([0.8])


def test_batched_sampling_is_keyed_and_stays_in_the_state_space():
    m = stablerl.make_model("lu_kumar")
    states = np.array([[1, 2, 3, 4], [0, 0, 0, 0], [5, 0, 5, 0]])
    actions = np.array([0, 8, 3])
    a = m.sample(states, actions, stablerl.Rng(7, 0, 0, "planning"))
    b = m.sample(states, actions, stablerl.Rng(7, 0, 0, "planning"))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[0].shape == (3, 4) and a[1].shape == (3,)
    assert np.all(a[0] >= 0) and np.all(np.abs(a[0] - states).sum(axis=1) <= 5)
    one, reward = m.sample([1, 1, 1, 1], 8, 3)  # one state, an int seed
    assert one.shape == (4,)


def test_transitions_are_a_distribution_that_the_sampler_follows():
    m = stablerl.make_model("two_queue")
    prob, nxt, reward = m.transitions([2, 1], 0)
    assert prob.sum() == pytest.approx(1.0)
    assert reward == pytest.approx(1 / 4)
    n = 40000
    draws, _ = m.sample(np.tile([2, 1], (n, 1)), np.zeros(n, dtype=np.int64), 5)
    law = {}
    for p, s in zip(prob, nxt):  # entries may repeat a next state
        law[tuple(s)] = law.get(tuple(s), 0.0) + p
    for s, p in law.items():
        freq = np.mean(np.all(draws == np.array(s), axis=1))
        assert abs(freq - p) < 5 * np.sqrt(p * (1 - p) / n), s


def test_queueing_structure_is_exposed():
    q = stablerl.make_model("lu_kumar").queueing
    assert q["num_classes"] == 4 and q["num_servers"] == 2
    assert q["service_rates"].shape == (2, 4)
    assert q["routing"][0, 1] == 1.0
    assert stablerl.make_model("random_walk").queueing is None


@pytest.mark.parametrize("states, actions, field", [
    (np.zeros((2, 3)), [0, 0], "states"),          # wrong dimension
    (np.zeros((2, 2, 2)), [0, 0], "states"),       # 3-D
    ([[0, 0], [1, 1]], [0], "actions"),            # one action for two states
    ([[0, 0]], [5], "actions"),                    # out of range
    ([[0, -1]], [0], "states"),                    # not a state
    ([[0, np.nan]], [0], "states"),                # NaN
])
def test_bad_arrays_are_errors_naming_the_argument(states, actions, field):
    m = stablerl.make_model("two_queue")
    with pytest.raises(stablerl.Error) as e:
        m.sample(states, actions, 1)
    assert e.value.field == field


def test_bad_parameters_raise_error_with_field_value_and_allowed():
    with pytest.raises(stablerl.Error) as e:
        stablerl.make_model("two_queue", params={"lambda": [1.5, 0.3]})
    assert isinstance(e.value, ValueError)
    assert (e.value.field, e.value.value) == ("lambda[1]", "1.5")
    assert "(0, 1]" in e.value.allowed
    with pytest.raises(stablerl.Error):
        stablerl.make_model("no_such_model")
    with pytest.raises(stablerl.Error):
        stablerl.make_model("two_queue", params=[1, 2])
    with pytest.raises(stablerl.Error):
        stablerl.make_model("two_queue", params={"lambda": object()})
