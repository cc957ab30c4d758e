#!/usr/bin/env python3
"""Does the precision move a model more than its training seed does? (issue 26)

    scripts/precision_seeds.py OUT/studies/NAME

reads a finished study whose sweep has two points that differ in `model.precision` (the base
in fp32 and `model.precision=bf16`), each trained with the same seeds (`sweep.replicates`),
as studies/precision/seeds.yaml runs, and prints markdown:
  - per training seed, each precision's test mean per-frame S_eps (the ablation's measure:
    the mean over the test trajectories of a rollout's mean per-frame Sinkhorn divergence),
    bf16 / fp32 for that seed, and the same for the final S_eps, the final W2 and the
    validation split's mean S_eps;
  - per precision, the mean, standard deviation and min-max over the seeds;
  - the verdict, by a rule fixed before the study ran:
      the precision's effect exceeds the seeds' spread when, on the test mean S_eps, the
      two precisions' values over the seeds do not overlap (every seed of one precision
      lies beyond every seed of the other) and the difference of the two means is larger
      than the larger of the two precisions' standard deviations over the seeds.
    With 3 seeds per precision, no overlap is the most extreme of the 20 equally likely
    orderings a rank test sees when precision does nothing (two-sided p = 0.1): the rule
    can only find an effect that stands clear of the seeds, never prove there is none.
    If the rule finds none, bf16 training is judged no worse than the seeds' own noise.
Standard library only; reads the store through scripts/study_tables.py's helpers.
"""
import argparse
import math
import os
import re
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_tables import load, resolve_record, summary  # noqa: E402

METRICS = (("test", "mean_sinkhorn", "test mean S_eps"), ("test", "final_sinkhorn", "test final S_eps"),
           ("test", "final_w2", "test final W2"), ("valid", "mean_sinkhorn", "valid mean S_eps"))


def precision_of(model):
    """The precision the model was trained in: its train summary's, else its point's name."""
    t = summary(model["train"]) or {}
    if t.get("precision"):
        return str(t["precision"])
    return "bf16" if "precision=bf16" in model.get("replicate_of", model["name"]) else "fp32"


def collect(run):
    """{precision: {seed index: model}}: the replicate index (0 for the point itself) is the
    training seed's offset from train.seed, the same for both precisions."""
    table = {}
    for m in run["sweep"]["models"]:
        table.setdefault(precision_of(m), {})[int(m.get("replicate", 0))] = m
    return table


def value(model, split, key):
    e = summary(model["evaluate"])
    if not e or e.get("status") != "ok":
        return None
    s = e.get("splits", {}).get(split)
    return s.get(key) if s else None


def train_seconds(model):
    t = summary(model["train"])
    return t.get("seconds") if t else None


def seed_of(model):
    """The training seed of a replicate: its name's ",seed=N", else its train summary's config's."""
    name = model["name"]
    if ",seed=" in name:
        return name.rsplit(",seed=", 1)[1]
    found = re.search(r"^\s*seed:\s*(\d+)", (summary(model["train"]) or {}).get("config", ""), re.M)
    return found.group(1) if found else "train.seed"


def fmt(x):
    return "n/a" if x is None else "%.5f" % x


def stats(values):
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return statistics.mean(values), sd, min(values), max(values)


def verdict(fp32, bf16):
    """The rule of the docstring on two lists of values, and the words that say it."""
    m32, s32, lo32, hi32 = stats(fp32)
    m16, s16, lo16, hi16 = stats(bf16)
    apart = hi16 < lo32 or hi32 < lo16
    difference = abs(m16 - m32)
    spread = max(s32, s16)
    exceeds = apart and difference > spread
    direction = "worse" if m16 > m32 else "better"
    words = ("bf16 is %s than fp32 by %.1f %% of fp32's mean; the difference of the means (%.5f) is %.2f times the "
             "larger standard deviation over the seeds (%.5f), and the two precisions' seeds %s."
             % (direction, 100 * (m16 / m32 - 1), difference, difference / spread if spread else math.inf, spread,
                "do not overlap" if apart else "overlap"))
    return exceeds, words


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study")
    args = parser.parse_args()
    run = resolve_record(load(os.path.join(args.study, "run.json")), args.study)
    table = collect(run)
    if set(table) != {"fp32", "bf16"}:
        sys.exit("precision_seeds: %s: the sweep's points are %s; it needs one fp32 and one bf16 point"
                 % (args.study, sorted(table)))
    seeds = sorted(set(table["fp32"]) & set(table["bf16"]))
    print("### Per training seed\n")
    header = "| training seed |" + "".join(" %s fp32 | bf16 | bf16 / fp32 |" % label for _, _, label in METRICS)
    print(header + " train s fp32 | bf16 |")
    print("|---|" + "---:|---:|---:|" * len(METRICS) + "---:|---:|")
    values = {(p, key, split): [] for p in ("fp32", "bf16") for split, key, _ in METRICS}
    for s in seeds:
        cells = []
        for split, key, _ in METRICS:
            a, b = value(table["fp32"][s], split, key), value(table["bf16"][s], split, key)
            if a is not None:
                values[("fp32", key, split)].append(a)
            if b is not None:
                values[("bf16", key, split)].append(b)
            cells.append("%s | %s | %s" % (fmt(a), fmt(b), "%.2f" % (b / a) if a and b is not None else "n/a"))
        times = [train_seconds(table[p][s]) for p in ("fp32", "bf16")]
        print("| %s | %s | %s |" % (seed_of(table["fp32"][s]), " | ".join(cells),
                                    " | ".join("n/a" if t is None else "%.0f" % t for t in times)))
    print("\n### Over the seeds: mean, standard deviation [min, max]\n")
    print("| measure | fp32 | bf16 | bf16 / fp32 (means) | fp32's max / min |")
    print("|---|---|---|---:|---:|")
    for split, key, label in METRICS:
        a, b = values[("fp32", key, split)], values[("bf16", key, split)]
        if len(a) < 2 or len(b) < 2:
            print("| %s | n/a | n/a | n/a | n/a |" % label)
            continue
        sa, sb = stats(a), stats(b)
        print("| %s | %.5f ± %.5f [%.5f, %.5f] | %.5f ± %.5f [%.5f, %.5f] | %.2f | %.2f |"
              % ((label,) + sa + sb + (sb[0] / sa[0], sa[3] / sa[2])))
    a, b = values[("fp32", "mean_sinkhorn", "test")], values[("bf16", "mean_sinkhorn", "test")]
    print("\n### Verdict (test mean S_eps, %d seeds per precision)\n" % len(seeds))
    if len(a) < 2 or len(a) != len(b):
        print("Not enough finished evaluations for a verdict (fp32 %d, bf16 %d)." % (len(a), len(b)))
        return 1
    exceeds, words = verdict(a, b)
    print(words)
    print("\n**The precision's effect %s the seeds' spread.**" % ("exceeds" if exceeds else "does not exceed"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
