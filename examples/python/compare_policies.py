"""MaxWeight, the grid planner and a policy written here in Python, side by side on the
Lu-Kumar network, with stablerl's stability verdict on each.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/compare_policies.py [STEPS]
"""

import sys

import stablerl


def main(steps):
    model = stablerl.make_model("lu_kumar", params={"reward": "linear"})
    names = model.action_names

    # The bad static priority of Lu and Kumar, written by hand: station 1 prefers class 4,
    # station 2 prefers class 2. Both station loads are 0.933, yet it is unstable.
    def bad_priority(q):
        s1 = "k4" if q[3] > 0 else ("k1" if q[0] > 0 else "idle")
        s2 = "k2" if q[1] > 0 else ("k3" if q[2] > 0 else "idle")
        return names.index("s1:%s,s2:%s" % (s1, s2))

    policies = {
        "maxweight": stablerl.make_policy(model, "maxweight"),
        "grid planner": stablerl.make_policy(model, "greedy-grid-sparse-sampling(C=4,H=8)"),
        "python bad priority": stablerl.make_policy(model, bad_priority),
    }
    print("%-20s %12s %12s  %s" % ("policy", "mean jobs", "samples/dec", "verdict"))
    for label, policy in policies.items():
        steps_here = steps // 10 if label == "grid planner" else steps
        sim = stablerl.simulate(policy, steps=steps_here, reps=4, seed=1, every=0)
        agg = sim.aggregate
        print("%-20s %12.4g %12.4g  %s" % (label, agg.time_avg_l1.mean, agg.samples_per_decision,
                                           sim.stability.verdict))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200000)
