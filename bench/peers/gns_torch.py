"""Times the PyTorch GNS (tests/oracle/gns_torch.py, the same network as models/gns) on the
graphs of BM_GnsForward / BM_GnsTrainStep, side by side with grain on the same machine.

  build/bench/grain_bench --write_gns /tmp/gns
  LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-pthread \\
    /usr/bin/python3 bench/peers/gns_torch.py --dir /tmp/gns --threads 1

Debian's python3-torch calls whatever libblas.so.3 resolves to; the reference BLAS is 20x
slower than OpenBLAS (libopenblas0-pthread, scripts/setup.sh --peers).
Prints one line per case: N, edges, latent, K, threads, precision, forward ms,
forward+backward ms (medians). --precision bf16 runs both under
torch.autocast("cpu", dtype=torch.bfloat16) (its Linear products through oneDNN), with
LayerNorm in float32 as autocast does from PyTorch 2 on (1.13 fails on it otherwise)."""
import argparse
import os
import statistics
import sys
import time

import numpy as np


def threads_argument():
    for i, word in enumerate(sys.argv):
        if word == "--threads" and i + 1 < len(sys.argv):
            return sys.argv[i + 1]
    return "1"


# OpenBLAS starts its own threads (one per core) unless told; torch's intra-op threads on
# top of them oversubscribe the cores. Both get --threads, set before torch loads.
os.environ["OPENBLAS_NUM_THREADS"] = threads_argument()
import torch  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "oracle"))
from gns_torch import Gns  # noqa: E402


def median_ms(fn, repetitions):
    fn()  # warm-up
    times = []
    for _ in range(repetitions):
        start = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--dir", required=True, help="folder written by grain_bench --write_gns")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repetitions", type=int, default=5)
    parser.add_argument("--precision", choices=("fp32", "bf16"), default="fp32")
    args = parser.parse_args()
    autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=args.precision == "bf16")
    if args.precision == "bf16":
        layer_norm = torch.nn.functional.layer_norm
        torch.nn.functional.layer_norm = lambda x, *a, **k: layer_norm(x.float(), *a, **k)
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    for n, latent in ((285, 32), (600, 64), (1945, 128)):
        stem = os.path.join(args.dir, f"gns_N{n}")
        nodes = torch.from_numpy(np.load(stem + "_nodes.npy").astype(np.float32))
        edges = torch.from_numpy(np.load(stem + "_edges.npy").astype(np.float32))
        index = torch.from_numpy(np.load(stem + "_senders_receivers.npy").astype(np.int64))
        senders, receivers = index[:, 0].contiguous(), index[:, 1].contiguous()
        model = Gns(nodes.shape[1], edges.shape[1], latent, latent, 2, 10)

        def forward():
            with torch.no_grad(), autocast:
                model(nodes, edges, senders, receivers)

        def train_step():
            model.zero_grad()
            with autocast:
                out = model(nodes, edges, senders, receivers)
            out.float().abs().sum().backward()

        f = median_ms(forward, args.repetitions)
        fb = median_ms(train_step, args.repetitions)
        print(f"N={n} edges={len(senders)} latent={latent} K=10 threads={args.threads} precision={args.precision} "
              f"forward_ms={f:.1f} forward_backward_ms={fb:.1f}",
              flush=True)


if __name__ == "__main__":
    main()
