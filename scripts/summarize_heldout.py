"""Summarizes scripts/heldout_compare.sh: per arm success, medians of the time to the first
solution and of the first and best costs (solved trials), and the paper's regrets of the model
against the baseline's per-instance medians. A trial without a solution file counts as failed."""
import os
import statistics
import sys

import yaml

out = sys.argv[1]
arms = {}
for arm in ("baseline", "model"):
    for i in range(10):
        for s in range(10):
            path = f"{out}/{arm}_{i:04d}_{s}.yaml"
            if os.path.exists(path):
                sols = yaml.safe_load(open(path))["solutions"]
                arms[(arm, i, s)] = (sols[0]["time_s"], sols[0]["cost"], sols[-1]["cost"])
            else:
                arms[(arm, i, s)] = None
for arm in ("baseline", "model"):
    solved = [v for k, v in arms.items() if k[0] == arm and v]
    print(f"{arm}: success {len(solved)}/100, median time to first {statistics.median(v[0] for v in solved):.2f} s, "
          f"first cost {statistics.median(v[1] for v in solved):.1f} s, best cost {statistics.median(v[2] for v in solved):.1f} s")
for index, name in ((0, "duration"), (1, "first cost"), (2, "best cost")):
    regrets = []
    for i in range(10):
        base = [arms[("baseline", i, s)][index] for s in range(10) if arms[("baseline", i, s)]]
        if base:
            m = statistics.median(base)
            regrets += [100 * (arms[("model", i, s)][index] - m) / m for s in range(10) if arms[("model", i, s)]]
    print(f"median regret of the model, {name}: {statistics.median(regrets):+.1f} %")
