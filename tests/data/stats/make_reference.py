#!/usr/bin/env python3
"""Mann-Whitney U reference values for grain's statistics tests (reports/statistics.h):
fixed samples, and scipy.stats.mannwhitneyu's U of the first sample and two-sided p-value for
each method (auto, exact where there are no ties, asymptotic with continuity correction).

    /usr/bin/python3 tests/data/stats/make_reference.py > tests/data/stats/mannwhitneyu.json
"""
import json

import numpy as np
import scipy
from scipy import stats

rng = np.random.default_rng(20261223)


def case(name, x, y):
    x, y = [float(v) for v in x], [float(v) for v in y]
    out = {"name": name, "x": x, "y": y}
    ties = len(set(x + y)) < len(x) + len(y)
    for method in ("auto", "asymptotic") + (() if ties else ("exact",)):
        r = stats.mannwhitneyu(x, y, alternative="two-sided", method=method, use_continuity=True)
        out[method] = {"u": float(r.statistic), "p": float(r.pvalue)}
    return out


cases = [
    case("exact, 5 against 5, apart", [1.0, 2.0, 3.0, 4.0, 5.0], [6.0, 7.0, 8.0, 9.0, 10.0]),
    case("exact, 6 against 7, interleaved", rng.normal(0, 1, 6), rng.normal(0.5, 1, 7)),
    case("exact, 3 against 12", rng.normal(0, 1, 3), rng.normal(1.0, 1, 12)),
    case("exact, 8 against 8, shifted by 1 sd", rng.normal(0, 1, 8), rng.normal(1, 1, 8)),
    case("asymptotic, 20 against 20, shifted by 0.5 sd", rng.normal(0, 1, 20), rng.normal(0.5, 1, 20)),
    case("asymptotic, 30 against 25, no shift", rng.lognormal(0, 0.2, 30), rng.lognormal(0, 0.2, 25)),
    case("asymptotic, ties, 10 against 12", rng.integers(0, 5, 10), rng.integers(1, 6, 12)),
    case("ties, 4 against 4 (auto takes asymptotic)", [1, 2, 2, 3], [2, 3, 3, 4]),
    case("identical samples", [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 4.0]),
    case("timings, 10 against 10, 10 % slower", rng.lognormal(0, 0.03, 10), rng.lognormal(np.log(1.1), 0.03, 10)),
]
print(json.dumps({"tool": "scipy.stats.mannwhitneyu %s (alternative two-sided, use_continuity True)"
                  % scipy.__version__, "cases": cases}, indent=1))
