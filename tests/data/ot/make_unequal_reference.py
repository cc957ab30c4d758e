#!/usr/bin/python3
"""Writes seeded point clouds of different sizes and their exact Wasserstein-2 from POT.

Run with Debian's python3 (numpy and python3-pot):  /usr/bin/python3 make_unequal_reference.py
It writes ot_unequal_<name>_x.npy / _y.npy (float64 [N,3]) beside this script and the
values into unequal_reference.json. grain's tests read both; rerunning reproduces them.
"""
import json
import os

import numpy as np
import ot

HERE = os.path.dirname(os.path.abspath(__file__))

# name, points in x, points in y, seed. The second cloud is shifted and stretched so the
# plan is not close to the identity.
CASES = [("N500_M137", 500, 137, 20240601), ("N60_M45", 60, 45, 20240602)]


def clouds(n, m, seed):
    generator = np.random.default_rng(seed)
    extent = np.array([0.1, 0.2, 0.05])
    x = generator.random((n, 3)) * extent
    y = generator.random((m, 3)) * extent * np.array([1.3, 0.8, 1.1]) + np.array([0.02, -0.01, 0.005])
    return x.astype(np.float64), y.astype(np.float64)


def main():
    reference = {
        "description": "Exact Wasserstein-2 between seeded float64 clouds of different sizes, "
                       "uniform weights 1/n and 1/m, squared Euclidean cost.",
        "tool": "POT %s ot.emd2(a, b, M, numItermax=10**8) with M = ot.dist(x, y) (squared "
                "Euclidean); numpy %s" % (ot.__version__, np.__version__),
        "generator": "tests/data/ot/make_unequal_reference.py",
        "cases": {},
    }
    for name, n, m, seed in CASES:
        x, y = clouds(n, m, seed)
        x_file, y_file = "ot_unequal_%s_x.npy" % name, "ot_unequal_%s_y.npy" % name
        np.save(os.path.join(HERE, x_file), x)
        np.save(os.path.join(HERE, y_file), y)
        a, b = np.full(n, 1.0 / n), np.full(m, 1.0 / m)
        cost = ot.dist(x, y, metric="sqeuclidean")
        w2_squared, log = ot.emd2(a, b, cost, numItermax=10**8, log=True)
        if log["warning"] is not None:
            raise RuntimeError("%s: POT did not converge: %s" % (name, log["warning"]))
        reference["cases"][name] = {
            "x_file": x_file, "y_file": y_file, "n": n, "m": m, "seed": seed,
            "w2_squared": float(w2_squared), "w2": float(np.sqrt(w2_squared)),
        }
    with open(os.path.join(HERE, "unequal_reference.json"), "w") as out:
        json.dump(reference, out, indent=1)
        out.write("\n")


if __name__ == "__main__":
    main()
