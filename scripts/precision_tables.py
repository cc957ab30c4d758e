#!/usr/bin/env python3
"""Markdown tables comparing two finished runs of one study that differ in precision (issue
14): e.g. configs/repro.yaml in fp32 and with --set sweep.base.model.precision=bf16 (every
model trained in bf16) or --set sweep.base.model.rollout_precision=bf16 (the fp32 models
rolled out in bf16).

    scripts/precision_tables.py OUT/studies/A OUT/studies/B [--labels fp32 bf16]

prints, from each run's run.json and stage summaries:
  - per model of the sweep: the mean over the test trajectories of the mean per-frame
    Sinkhorn divergence (the ablation's measure), in A and B, B / A - 1, the rollouts that
    finished, and each model's training time and its rollouts' precision;
  - Table I: per target case, the mean over the planner seeds of the optimal trajectory's
    S_eps as the planning dynamics predicts it and as the MPM executes it, in A and B;
  - the wall time of every stage in A and B.
Standard library only; reads the store through scripts/study_tables.py's helpers.
"""
import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_tables import load, resolve_record, summary  # noqa: E402


def run_of(study):
    return resolve_record(load(os.path.join(study, "run.json")), study)


def change(a, b):
    return "%+.1f %%" % (100 * (b / a - 1)) if a and b is not None else "n/a"


def fmt(x):
    return "n/a" if x is None else "%.5f" % x


def model_rows(a, b, labels):
    rows = ["| model | test mean S_eps, %s | %s | change | rollouts ok (%s / %s) | train s (%s / %s) | rollouts in |"
            % (labels[0], labels[1], labels[0], labels[1], labels[0], labels[1]),
            "|---|---|---|---|---|---|---|"]
    models_b = {m["name"]: m for m in b["sweep"]["models"]}
    changes = []
    for m in a["sweep"]["models"]:
        if m["name"] not in models_b:
            continue
        ea, eb = summary(m["evaluate"]), summary(models_b[m["name"]]["evaluate"])
        ta, tb = summary(m["train"]), summary(models_b[m["name"]]["train"])

        def test(e):
            return e["splits"]["test"] if e and e.get("status") == "ok" and "test" in e.get("splits", {}) else None

        sa, sb = test(ea), test(eb)
        va = sa.get("mean_sinkhorn") if sa else None
        vb = sb.get("mean_sinkhorn") if sb else None
        if va and vb:
            changes.append(vb / va - 1)

        def ok(s):
            return "%d/%d" % (s.get("ok", 0), s.get("trajectories", 0)) if s else "n/a"

        def seconds(t):
            return "%.0f" % t["seconds"] if t and "seconds" in t else "n/a"

        rows.append("| %s | %s | %s | %s | %s / %s | %s / %s | %s / %s |" % (
            m["name"], fmt(va), fmt(vb), change(va, vb), ok(sa), ok(sb), seconds(ta), seconds(tb),
            ea.get("precision", "fp32") if ea else "n/a", eb.get("precision", "fp32") if eb else "n/a"))
    if changes:
        rows.append("")
        rows.append("Across the %d models: change of the test mean S_eps, median %+.1f %%, range %+.1f %% .. %+.1f %%."
                    % (len(changes), 100 * statistics.median(changes), 100 * min(changes), 100 * max(changes)))
    return "\n".join(rows)


def table_one(a, b, labels):
    def by_case(run):
        cases = {}
        for p in run.get("planning", {}).get("plans", []):
            s, x = summary(p["plan"]), summary(p.get("execute", ""))
            if s is None:
                continue
            c = cases.setdefault(s["case"], {"predicted": [], "executed": [], "precision": s.get("precision", "fp32")})
            if s.get("sinkhorn_optimal") is not None:
                c["predicted"].append(s["sinkhorn_optimal"])
            if x and x.get("sinkhorn_executed_optimal") is not None:
                c["executed"].append(x["sinkhorn_executed_optimal"])
        return cases

    ca, cb = by_case(a), by_case(b)
    rows = ["| case | predicted optimum, %s | %s | change | executed in the MPM, %s | %s | change | rollouts in |"
            % (labels[0], labels[1], labels[0], labels[1]),
            "|---|---|---|---|---|---|---|---|"]
    for case in sorted(ca):
        if case not in cb:
            continue
        mean = lambda v: statistics.mean(v) if v else None  # noqa: E731
        pa, pb = mean(ca[case]["predicted"]), mean(cb[case]["predicted"])
        xa, xb = mean(ca[case]["executed"]), mean(cb[case]["executed"])
        rows.append("| %s | %s | %s | %s | %s | %s | %s | %s / %s |" % (
            case, fmt(pa), fmt(pb), change(pa, pb), fmt(xa), fmt(xb), change(xa, xb),
            ca[case]["precision"], cb[case]["precision"]))
    return "\n".join(rows)


def stage_rows(a, b, labels):
    rows = ["| stage | jobs run, %s | %s | wall s, %s | %s |" % (labels[0], labels[1], labels[0], labels[1]),
            "|---|---|---|---|---|"]
    total = [0.0, 0.0]
    for name, s in a["stages"].items():
        t = b["stages"].get(name, {})
        run_a, run_b = s["jobs"] - s["skipped"], t.get("jobs", 0) - t.get("skipped", 0)
        total[0] += s.get("seconds", 0.0)
        total[1] += t.get("seconds", 0.0)
        rows.append("| %s | %d | %d | %.0f | %.0f |" % (name, run_a, run_b, s.get("seconds", 0.0), t.get("seconds", 0.0)))
    rows.append("| **total** | | | **%.0f** | **%.0f** |" % tuple(total))
    return "\n".join(rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--labels", nargs=2, default=["A", "B"])
    args = parser.parse_args()
    a, b = run_of(args.a), run_of(args.b)
    for title, text in (("Models (test split)", model_rows(a, b, args.labels)),
                        ("Table I", table_one(a, b, args.labels)),
                        ("Wall time per stage", stage_rows(a, b, args.labels))):
        print("### " + title + "\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
