"""Times grain's metrics and their Python peers side by side on the same clouds.

Run with Debian's interpreter, which has python3-numpy, python3-scipy, python3-pot (and,
after `scripts/setup.sh --peers`, python3-torch):

    /usr/bin/python3 bench/peers/ot_peers.py [--build build] [--sizes 500 1360 4000]

The clouds are the benchmark clouds of bench/metrics_bench.cc (two independent uniform
clouds of N points in a 0.1 x 0.2 x 0.05 m box), written by `grain_bench --write_clouds`.
Every tool runs on one thread. Times are medians over repeats, per call, including the
cost matrix where the tool needs one. grain's time is the `seconds` its CLI reports
(compute only, file reading excluded). Prints a Markdown table.

Peers:
- GeomLoss SamplesLoss("sinkhorn", p=2, blur=0.05, scaling=0.5, debias=True), tensorized
  backend. GeomLoss is not packaged for Debian; `geomloss_tensorized` below re-states its
  tensorized algorithm in torch (docs/reference.md, "Metrics", lists it step by step), so it runs the same
  tensor operations GeomLoss runs. Its value is printed next to grain's to show they agree.
- POT ot.sinkhorn2(a, b, M, reg=0.0025), M = squared Euclidean (no epsilon scaling, not
  debiased; returns <P, M>). grain's comparable run is its non-debiased Sinkhorn with cost
  |x-y|^2/2 at epsilon = reg/2, iterated until its marginals are within POT's stopThr 1e-9 (`--no-debias --blur sqrt(reg/2)
  --set sinkhorn.marginal_tolerance=1e-9`), whose 2 * transport_cost is POT's value.
- POT ot.emd2 (network simplex) and scipy.optimize.linear_sum_assignment, exact W2^2.
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[variable] = "1"

import numpy as np  # noqa: E402
import ot  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402
from scipy.spatial.distance import cdist  # noqa: E402

try:
    import torch  # noqa: E402

    torch.set_num_threads(1)
except ImportError:  # python3-torch not installed: the GeomLoss column stays empty
    torch = None


def geomloss_tensorized(x, y, blur=0.05, scaling=0.5, p=2):
    """GeomLoss's tensorized debiased Sinkhorn divergence, uniform weights, p = 2."""
    x = torch.from_numpy(x)
    y = torch.from_numpy(y)
    n, m = x.shape[0], y.shape[0]
    a_log = torch.full((n,), -math.log(n), dtype=x.dtype)
    b_log = torch.full((m,), -math.log(m), dtype=x.dtype)

    def cost(u, v):  # |u - v|^2 / 2, expanded as GeomLoss does
        return ((u * u).sum(-1)[:, None] - 2 * u @ v.T + (v * v).sum(-1)[None, :]) / 2

    c_xy, c_yx, c_xx, c_yy = cost(x, y), cost(y, x), cost(x, x), cost(y, y)

    def softmin(eps, c, h):
        return -eps * (h[None, :] - c / eps).logsumexp(1)

    both = torch.cat([x, y])
    diameter = (both.max(0).values - both.min(0).values).norm().item()
    eps_list = ([diameter ** p]
                + [math.exp(e) for e in np.arange(p * math.log(diameter), p * math.log(blur),
                                                  p * math.log(scaling))]
                + [blur ** p])
    eps = eps_list[0]
    f_ba, g_ab = softmin(eps, c_xy, b_log), softmin(eps, c_yx, a_log)
    f_aa, g_bb = softmin(eps, c_xx, a_log), softmin(eps, c_yy, b_log)
    for eps in eps_list:
        ft_ba, gt_ab = softmin(eps, c_xy, b_log + g_ab / eps), softmin(eps, c_yx, a_log + f_ba / eps)
        ft_aa, gt_bb = softmin(eps, c_xx, a_log + f_aa / eps), softmin(eps, c_yy, b_log + g_bb / eps)
        f_ba, g_ab = 0.5 * (f_ba + ft_ba), 0.5 * (g_ab + gt_ab)
        f_aa, g_bb = 0.5 * (f_aa + ft_aa), 0.5 * (g_bb + gt_bb)
    f_ba, g_ab, f_aa, g_bb = (softmin(eps, c_xy, b_log + g_ab / eps), softmin(eps, c_yx, a_log + f_ba / eps),
                              softmin(eps, c_xx, a_log + f_aa / eps), softmin(eps, c_yy, b_log + g_bb / eps))
    return ((f_ba - f_aa).mean() + (g_ab - g_bb).mean()).item()


def median_time(function, repeats):
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def grain_run(grain, metric, x_path, y_path, repeats, extra=()):
    runs = []
    for _ in range(repeats):
        out = subprocess.run([grain, "--threads", "1", "metric", metric, x_path, y_path, *extra],
                             check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out))
    return statistics.median(r["seconds"] for r in runs), runs[-1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", default="build", help="grain build folder")
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 1360, 4000])
    parser.add_argument("--clouds", help="folder with box_N*_{x,y}.npy (default: write them)")
    parser.add_argument("--no-scipy-4000", action="store_true", help="skip scipy at N > 2000 (~30 s)")
    args = parser.parse_args()
    grain = os.path.join(args.build, "runner", "grain")
    clouds = args.clouds or tempfile.mkdtemp(prefix="grain_peer_clouds_")
    if not args.clouds:
        subprocess.run([os.path.join(args.build, "bench", "grain_bench"), "--write_clouds", clouds], check=True)

    commit = subprocess.run([grain, "--version"], capture_output=True, text=True).stdout.strip()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    print(f"machine: {cpu}, {os.cpu_count()} cores; every tool on 1 thread; {commit}")
    print(f"peers: POT {ot.__version__}, scipy {scipy.__version__}, numpy {np.__version__}, "
          f"torch {torch.__version__ if torch else 'not installed'}\n")
    print("| N | metric | tool | median time per call | value |")
    print("|---|---|---|---|---|")
    reg = 0.0025
    for n in args.sizes:
        x_path, y_path = (os.path.join(clouds, f"box_N{n}_{s}.npy") for s in ("x", "y"))
        x, y = np.load(x_path), np.load(y_path)
        repeats = 7 if n <= 1500 else 3
        a = np.full(n, 1.0 / n)

        def row(metric, tool, seconds, value):
            print(f"| {n} | {metric} | {tool} | {seconds * 1e3:.1f} ms | {value:.12g} |", flush=True)

        seconds, record = grain_run(grain, "sinkhorn", x_path, y_path, repeats)
        row("Sinkhorn divergence", "grain", seconds, record["value"])
        if torch is not None:
            seconds, value = median_time(lambda: geomloss_tensorized(x, y), 3 if n <= 1500 else 1)
            row("Sinkhorn divergence", "GeomLoss tensorized (torch)", seconds, value)
        seconds, record = grain_run(grain, "sinkhorn", x_path, y_path, repeats,
                                    ["--no-debias", "--blur", repr(math.sqrt(reg / 2)),
                                     "--set", "sinkhorn.marginal_tolerance=1e-9"])
        row(f"entropic OT <P,M>, reg {reg}", "grain (converged)", seconds, 2 * record["transport_cost"])
        seconds, value = median_time(lambda: ot.sinkhorn2(a, a, ot.dist(x, y), reg), repeats)
        row(f"entropic OT <P,M>, reg {reg}", "POT sinkhorn2", seconds, float(value))
        seconds, record = grain_run(grain, "w2", x_path, y_path, repeats)
        row("exact W2^2", "grain", seconds, record["w2_squared"])
        seconds, value = median_time(lambda: ot.emd2(a, a, ot.dist(x, y), numItermax=10**8), repeats)
        row("exact W2^2", "POT emd2", seconds, float(value))
        if n <= 2000 or not args.no_scipy_4000:
            def scipy_w2():
                cost = cdist(x, y, "sqeuclidean")
                rows, cols = linear_sum_assignment(cost)
                return cost[rows, cols].mean()
            seconds, value = median_time(scipy_w2, repeats if n <= 1500 else 1)
            row("exact W2^2", "scipy linear_sum_assignment", seconds, value)
        seconds, record = grain_run(grain, "chamfer", x_path, y_path, repeats)
        row("Chamfer", "grain", seconds, record["value"])

    # Far-apart distributions, where assignment solvers work hardest: the example clouds.
    examples = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples", "clouds")
    x_path, y_path = os.path.join(examples, "heap.npy"), os.path.join(examples, "layer.npy")
    x, y = np.load(x_path), np.load(y_path)
    n = len(x)
    a = np.full(n, 1.0 / n)
    label = f"{n} (heap vs layer)"
    seconds, record = grain_run(grain, "w2", x_path, y_path, 5)
    print(f"| {label} | exact W2^2 | grain | {seconds * 1e3:.1f} ms | {record['w2_squared']:.12g} |")
    seconds, value = median_time(lambda: ot.emd2(a, a, ot.dist(x, y), numItermax=10**8), 5)
    print(f"| {label} | exact W2^2 | POT emd2 | {seconds * 1e3:.1f} ms | {float(value):.12g} |")
    def scipy_w2():
        cost = cdist(x, y, "sqeuclidean")
        return cost[linear_sum_assignment(cost)].mean()
    seconds, value = median_time(scipy_w2, 3)
    print(f"| {label} | exact W2^2 | scipy linear_sum_assignment | {seconds * 1e3:.1f} ms | {value:.12g} |")


if __name__ == "__main__":
    sys.exit(main())
