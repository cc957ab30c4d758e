#!/usr/bin/env python3
"""Markdown tables of a finished grain study, drawn from its run.json and stage summaries.

    scripts/study_tables.py OUT/studies/NAME [--copy DEST]

prints, for the README of a committed result (results/<name>/README.md):
  - the wall time of every stage of the run (run.json),
  - per model of the sweep: the median and quartiles over the test trajectories of the mean
    per-frame Sinkhorn divergence and of the final one, the rollouts that finished, the
    training time and the kept record; the baselines of the same trajectories beside them,
  - containment per model and split (sand leaked through the cup wall, the share of the
    cavity's sand outside it, the resting-sand bias) and, with sweep.replicates, the mean and
    min-max over each point's replicates,
  - Table I: per target case, mean and standard deviation over the planner seeds of
    S_eps(target, initial state), of the initial and the optimal trajectory as the planning
    dynamics predicts them and as the MPM executes them, and the rollouts per seed.
With --copy DEST it also copies the study's record, report and every stage summary (JSON
only: no HDF5, checkpoints or pictures) into DEST, laid out as an out folder
(studies/<name>/run.json, store/<stage>/<hash>/summary.json) that grain compare reads, each
job with a manifest.json listing what the copy left out (as `grain prune` writes it).
Standard library only.
"""
import argparse
import json
import os
import shutil
import statistics
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def resolve(path, out):
    """A store path of run.json made absolute, as grain reads it (formats/records.h):
    relative paths (schema 2) join the out folder; an absolute path (schema 1) that does not
    exist is looked up from its last "store" segment under the out folder."""
    if not path:
        return path
    if not os.path.isabs(path):
        return os.path.normpath(os.path.join(out, path))
    if os.path.exists(path):
        return path
    parts = path.split(os.sep)
    if "store" in parts:
        k = len(parts) - 1 - parts[::-1].index("store")
        return os.path.join(out, *parts[k:])
    return path


def resolve_record(run, study):
    out = os.path.normpath(os.path.join(os.path.abspath(study), "..", ".."))
    for s in run.get("stages", {}).values():
        s["paths"] = [resolve(p, out) for p in s.get("paths", [])]
    for m in run.get("sweep", {}).get("models", []):
        m["train"], m["evaluate"] = resolve(m["train"], out), resolve(m["evaluate"], out)
    if run.get("baseline"):
        run["baseline"] = resolve(run["baseline"], out)
    for p in run.get("planning", {}).get("plans", []):
        p["plan"], p["execute"] = resolve(p["plan"], out), resolve(p.get("execute", ""), out)
    return run


def summary(folder):
    path = os.path.join(folder, "summary.json")
    return load(path) if os.path.exists(path) else None


def quartiles(values):
    """(q1, median, q3) by linear interpolation (numpy's default), or None."""
    if not values:
        return None
    v = sorted(values)

    def q(p):
        x = p * (len(v) - 1)
        lo = int(x)
        hi = min(lo + 1, len(v) - 1)
        return v[lo] + (v[hi] - v[lo]) * (x - lo)

    return q(0.25), q(0.5), q(0.75)


def fmt(x):
    return "–" if x is None else "%.4g" % x


def fmt_q(values):
    r = quartiles(values)
    return "–" if r is None else "%s [%s, %s]" % (fmt(r[1]), fmt(r[0]), fmt(r[2]))


def mean_std(values):
    if not values:
        return "–"
    if len(values) == 1:
        return fmt(values[0])
    return "%s ± %s" % (fmt(statistics.mean(values)), fmt(statistics.stdev(values)))


def split_values(split, key):
    return [t[key] for t in split.get("per_trajectory", []) if t.get("status") == "ok" and t.get(key) is not None]


def stage_table(run):
    rows = ["| stage | jobs | from the store | ok | failed | wall s |", "|---|---|---|---|---|---|"]
    total = 0.0
    for name, s in run["stages"].items():
        total += s.get("seconds", 0.0)
        rows.append("| %s | %d | %d | %d | %d | %.0f |" % (name, s["jobs"], s["skipped"], s["ok"],
                                                          s["failed"] + s["errors"], s.get("seconds", 0.0)))
    rows.append("| **total** | | | | | **%.0f** (%.1f min) |" % (total, total / 60))
    return "\n".join(rows)


def model_table(run, split_name):
    rows = ["| model | mean per-frame S_eps: mean | median [q1, q3] | final S_eps, median [q1, q3] | rollouts ok | "
            "sand leaked through the wall (rollout / MPM) | train s | kept step |",
            "|---|---|---|---|---|---|---|---|"]
    for m in run["sweep"]["models"]:
        e = summary(m["evaluate"])
        t = summary(m["train"])
        if e is None or e.get("status") != "ok" or split_name not in e.get("splits", {}):
            rows.append("| %s | (no evaluation) | | | | | | |" % m["name"])
            continue
        s = e["splits"][split_name]
        leaked = sum(x.get("leaked", 0) for x in s["per_trajectory"])
        truth = sum(x.get("truth_leaked", 0) for x in s["per_trajectory"])
        kept = "–"
        if t and t.get("kept_epoch") is not None:
            kept = str(t["kept_epoch"] * t.get("steps_per_epoch", 1)) if "steps_per_epoch" in t else "epoch %s" % t["kept_epoch"]
        rows.append("| %s | %s | %s | %s | %d/%d | %d / %d | %.0f | %s |" % (
            m["name"], fmt(s.get("mean_sinkhorn")), fmt_q(split_values(s, "mean_sinkhorn")), fmt_q(split_values(s, "final_sinkhorn")),
            s["ok"], s["trajectories"], leaked, truth, (t or {}).get("seconds", 0.0), kept))
    b = summary(run["baseline"]) if run.get("baseline") else None
    if b and b.get("status") == "ok":
        for name, v in b["baselines"].items():
            s = v["splits"].get(split_name)
            if not s:
                continue
            rows.append("| *baseline %s* | %s | %s | %s | %d/%d | | | |" % (
                name, fmt(s.get("mean_sinkhorn")), fmt_q(split_values(s, "mean_sinkhorn")), fmt_q(split_values(s, "final_sinkhorn")),
                s["ok"], s["trajectories"]))
    return "\n".join(rows)


def table_one(run):
    cases = {}
    for p in run.get("planning", {}).get("plans", []):
        plan = summary(p["plan"])
        if plan is None or plan.get("status") != "ok":
            continue
        ex = summary(p["execute"]) if p.get("execute") else None
        c = cases.setdefault(plan["case"], {})
        for key in ("sinkhorn_initial_state", "sinkhorn_initial_trajectory", "sinkhorn_optimal", "rollouts"):
            if isinstance(plan.get(key), (int, float)):
                c.setdefault(key, []).append(plan[key])
        for key in ("sinkhorn_executed_initial", "sinkhorn_executed_optimal"):
            if ex and isinstance(ex.get(key), (int, float)):
                c.setdefault(key, []).append(ex[key])
    if not cases:
        return "No plans."
    rows = ["| case | S(target, initial state) | initial trajectory, predicted | initial trajectory, executed | "
            "optimum, predicted | optimum, executed | predicted optimum / initial | executed optimum better | "
            "rollouts per seed |", "|---|---|---|---|---|---|---|---|---|"]
    for case in sorted(cases):
        c = cases[case]
        g = lambda k: c.get(k, [])
        ratio = "–"
        if g("sinkhorn_optimal") and g("sinkhorn_initial_trajectory"):
            ratio = "%.3f" % (statistics.mean(g("sinkhorn_optimal")) / statistics.mean(g("sinkhorn_initial_trajectory")))
        better = "–"
        if g("sinkhorn_executed_optimal") and g("sinkhorn_executed_initial"):
            better = "yes" if statistics.mean(g("sinkhorn_executed_optimal")) < statistics.mean(
                g("sinkhorn_executed_initial")) else "no"
        rollouts = "%d" % max(g("rollouts")) if g("rollouts") else "–"
        rows.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            case, mean_std(g("sinkhorn_initial_state")), mean_std(g("sinkhorn_initial_trajectory")),
            mean_std(g("sinkhorn_executed_initial")), mean_std(g("sinkhorn_optimal")),
            mean_std(g("sinkhorn_executed_optimal")), ratio, better, rollouts))
    return "\n".join(rows)


def containment_table(run):
    """Per model and split (issue 22): the most sand a rollout leaked through the cup wall, the
    mean share of the cavity's sand (per the MPM) that the rollout has outside it, and the
    one-step resting-sand bias (in g) with its drift over 50 frames, and the wall's learned
    stiffness (the change of that acceleration per metre the sand is lowered, per frame^2)."""
    rows = ["| model | split | rollouts' contact | most leaked / sand | mean share outside the cavity | "
            "resting bias (g) | its drift in 50 frames (m) | wall stiffness (1/frame^2) |",
            "|---|---|---|---|---|---|---|---|"]
    for m in run["sweep"]["models"]:
        e = summary(m["evaluate"])
        if e is None:
            continue
        for split_name in ("test", "valid"):
            s = e.get("splits", {}).get(split_name)
            if not s or "mean_cavity_outside" not in s:
                continue
            sand = max((t.get("sand", 0) for t in s["per_trajectory"]), default=0)
            rows.append("| %s | %s | %s | %s / %s | %s | %s | %s | %s |" % (
                m["name"], split_name, e.get("cup_contact", "none"), s.get("most_leaked"), sand,
                fmt(s.get("mean_cavity_outside")), fmt(s.get("resting_bias_z_g")), fmt(s.get("resting_drift")),
                fmt(s.get("resting_stiffness"))))
    return "\n".join(rows) if len(rows) > 2 else "No containment records (evaluations from before issue 22)."


def replicate_table(run):
    """Per sweep point with replicates: the mean and the min-max over its replicates of the
    split's mean rollout S_eps, and the most any leaked."""
    groups = {}
    for m in run["sweep"]["models"]:
        groups.setdefault(m.get("replicate_of", m["name"]), []).append(m)
    if all(len(g) == 1 for g in groups.values()):
        return None
    rows = ["| point | replicates | test mean S_eps: mean [min, max] | valid mean S_eps: mean [min, max] | "
            "most leaked (test, valid) |", "|---|---|---|---|---|"]
    for name, models in groups.items():
        cells = []
        leaked = []
        for split_name in ("test", "valid"):
            values, most = [], 0
            for m in models:
                e = summary(m["evaluate"])
                s = (e or {}).get("splits", {}).get(split_name)
                if s and s.get("mean_sinkhorn") is not None:
                    values.append(s["mean_sinkhorn"])
                    most = max(most, s.get("most_leaked") or 0)
            cells.append("%s [%s, %s]" % (fmt(statistics.mean(values)), fmt(min(values)), fmt(max(values)))
                         if values else "–")
            leaked.append(str(most))
        rows.append("| %s | %d | %s | %s | %s |" % (name, len(models), cells[0], cells[1], ", ".join(leaked)))
    return "\n".join(rows)


def timing_table(run):
    rows = ["| model | GNS ms per rollout step (median over test rollouts) | MPM ms per frame, same trajectories | "
            "MPM / GNS | GNS threads | MPM threads |", "|---|---|---|---|---|---|"]
    for m in run["sweep"]["models"]:
        e = summary(m["evaluate"])
        if e is None or e.get("status") != "ok" or "test" not in e.get("splits", {}):
            continue
        s = e["splits"]["test"]
        gns = [t["gns_seconds_per_step"] for t in s["per_trajectory"] if t.get("gns_seconds_per_step")]
        mpm = [t["mpm_seconds_per_frame"] for t in s["per_trajectory"] if t.get("mpm_seconds_per_frame")]
        if not gns or not mpm:
            continue
        g, p = statistics.median(gns), statistics.median(mpm)
        rows.append("| %s | %.2f | %.2f | %.2f | %s | %s |" % (m["name"], 1e3 * g, 1e3 * p, p / g,
                                                            e.get("provenance", {}).get("threads", "–"),
                                                            e.get("mpm_threads", "–")))
    return "\n".join(rows)


def copy_evidence(study, run, dest):
    # DEST is laid out as an out folder (studies/NAME/ and store/), so that grain report
    # and grain compare read it as they read the study itself.
    record = os.path.join(dest, "studies", os.path.basename(os.path.normpath(study)))
    os.makedirs(record, exist_ok=True)
    for name in ("run.json", "study.yaml", "overrides.txt", "report.html"):
        if os.path.exists(os.path.join(study, name)):
            shutil.copy2(os.path.join(study, name), os.path.join(record, name))
    folders = []
    for s in run["stages"].values():
        folders += s.get("paths", [])
    for folder in folders:
        src = os.path.join(folder, "summary.json")
        if not os.path.exists(src):
            continue
        stage, job = os.path.basename(os.path.dirname(folder)), os.path.basename(folder)
        os.makedirs(os.path.join(dest, "store", stage, job), exist_ok=True)
        shutil.copy2(src, os.path.join(dest, "store", stage, job, "summary.json"))
        write_pruned_manifest(folder, os.path.join(dest, "store", stage, job))


def write_pruned_manifest(source, copy):
    """The copy's manifest.json (formats/manifest.h): its summary as the source's manifest lists
    it, and every other output listed as left out, so that grain serves the copy's records and
    redoes the job where a run needs its outputs (`grain prune` does the same in place)."""
    manifest_path = os.path.join(source, "manifest.json")
    if not os.path.exists(manifest_path):
        return  # written before manifests: the copy, like the source, holds records only
    manifest = json.load(open(manifest_path))
    kept = [e for e in manifest["files"] if e["path"] == "summary.json"]
    left = [e for e in manifest["files"] if e["path"] != "summary.json"] + manifest.get("left_out", [])
    pruned = {"grain_manifest": manifest["grain_manifest"], "files": kept,
              "left_out": sorted(left, key=lambda e: e["path"])}
    with open(os.path.join(copy, "manifest.json"), "w") as f:
        json.dump(pruned, f, indent=1)
        f.write("\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="OUT/studies/NAME, the folder holding run.json")
    parser.add_argument("--copy", help="copy the record, report and stage summaries here")
    args = parser.parse_args()
    path = os.path.join(args.study, "run.json")
    if not os.path.exists(path):
        print("study_tables: %s does not exist (give OUT/studies/NAME of a finished run)" % path, file=sys.stderr)
        return 2
    run = resolve_record(load(path), args.study)
    prov = run.get("provenance", {})
    print("Study `%s` (config `%s`), commit %s, %s threads, seed %s.\n" % (
        run.get("study"), run.get("config"), prov.get("commit"), prov.get("threads"), prov.get("seed")))
    print("### Wall time per stage\n\n" + stage_table(run) + "\n")
    for split in ("test", "valid"):
        print("### Rollouts on the %s trajectories\n\n" % split + model_table(run, split) + "\n")
    print("### Containment\n\n" + containment_table(run) + "\n")
    replicates = replicate_table(run)
    if replicates:
        print("### Replicates\n\n" + replicates + "\n")
    print("### Table I\n\n" + table_one(run) + "\n")
    print("### A GNS step against an MPM frame\n\n" + timing_table(run) + "\n")
    if args.copy:
        copy_evidence(args.study, run, args.copy)
    return 0


if __name__ == "__main__":
    sys.exit(main())
