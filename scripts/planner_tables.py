#!/usr/bin/env python3
"""Table I per planner (issue 36), from a study's record and stored summaries.

    python3 scripts/planner_tables.py OUT/studies/NAME [--reference cmaes]

Per case and planner, the mean (min-max) over seeds of the final J and S_eps predicted by
the planning dynamics and executed in the MPM, and the initial trajectory's; per planner,
the rollout-equivalents and seconds each run needed for its best J so far to reach the
reference planner's final J on the same case and seed (the first history record at or
below it), and how many runs reached it. Markdown on stdout.
"""
import argparse
import json
import os
import statistics
import sys


def load(folder, path):
    full = path if os.path.isabs(path) else os.path.join(folder, path)
    with open(os.path.join(full, "summary.json")) as f:
        return json.load(f)


def spread(values):
    values = [v for v in values if v is not None]
    if not values:
        return "–"
    return f"{statistics.mean(values):.4g} ({min(values):.3g}–{max(values):.3g})"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", help="OUT/studies/NAME")
    parser.add_argument("--reference", default="cmaes", help="the planner whose final J the others must reach")
    args = parser.parse_args()
    record = json.load(open(os.path.join(args.study, "run.json")))
    out = os.path.normpath(os.path.join(args.study, "..", ".."))
    runs = {}  # (case, planner, seed) -> (plan, execute)
    for entry in record["planning"]["plans"]:
        plan = load(out, entry["plan"])
        if plan.get("status") != "ok":
            continue
        execute = load(out, entry["execute"]) if entry.get("execute") else {}
        runs[(str(plan["case"]), plan["planner"], plan["seed"])] = (plan, execute)
    if not runs:
        sys.exit("no plans in " + args.study)
    cases = sorted({k[0] for k in runs}, key=lambda c: (not c.isdigit(), int(c) if c.isdigit() else 0, c))
    planners = sorted({k[1] for k in runs}, key=lambda p: (p != args.reference, p))
    commits = sorted({p["commit"] if "commit" in p else p.get("provenance", {}).get("commit", "?")
                      for p, _ in runs.values()})
    print(f"Plans of {args.study} (commits {', '.join(commits)}); mean (min–max) over seeds.\n")
    print("| case | planner | seeds | J initial | J optimal, predicted | S_eps initial, predicted | S_eps optimal, "
          "predicted | S_eps initial, executed | S_eps optimal, executed | rollout-equivalents | seconds |")
    print("|---" * 11 + "|")
    for c in cases:
        for p in planners:
            group = [v for k, v in runs.items() if k[0] == c and k[1] == p]
            if not group:
                continue
            col = lambda f: [f(plan, ex) for plan, ex in group]
            print(f"| {c} | {p} | {len(group)} | {spread(col(lambda a, b: a.get('J_initial')))} | "
                  f"{spread(col(lambda a, b: a.get('J_optimal')))} | "
                  f"{spread(col(lambda a, b: a.get('sinkhorn_initial_trajectory')))} | "
                  f"{spread(col(lambda a, b: a.get('sinkhorn_optimal')))} | "
                  f"{spread(col(lambda a, b: b.get('sinkhorn_executed_initial')))} | "
                  f"{spread(col(lambda a, b: b.get('sinkhorn_executed_optimal')))} | "
                  f"{spread(col(lambda a, b: a.get('rollout_equivalents', a.get('rollouts'))))} | "
                  f"{spread(col(lambda a, b: a.get('seconds')))} |")
    print(f"\nReaching {args.reference}'s final J on the same case and seed (the first record of the "
          "planner's history whose best J so far is at or below it):\n")
    print("| planner | runs | reached | rollout-equivalents to reach it, mean (min–max) of those reached | "
          "its share of the reference's rollout-equivalents | seconds to reach it |")
    print("|---|---|---|---|---|---|")
    for p in planners:
        if p == args.reference:
            continue
        reached, shares, seconds, total = [], [], [], 0
        for (c, planner, seed), (plan, _) in runs.items():
            ref = runs.get((c, args.reference, seed))
            if planner != p or ref is None or ref[0].get("J_optimal") is None:
                continue
            total += 1
            goal = ref[0]["J_optimal"]
            ref_spent = ref[0].get("rollout_equivalents", ref[0].get("rollouts"))
            for h in plan.get("history", []):
                if h.get("best_so_far") is not None and h["best_so_far"] <= goal:
                    spent = h.get("equivalents", h.get("rollouts"))
                    reached.append(spent)
                    shares.append(spent / ref_spent)
                    seconds.append(h.get("seconds"))
                    break
        print(f"| {p} | {total} | {len(reached)} | {spread(reached)} | {spread(shares)} | {spread(seconds)} |")


if __name__ == "__main__":
    main()
