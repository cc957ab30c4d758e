#!/usr/bin/python3
"""One round's table of the containment issues (results/containment/README.md).

    /usr/bin/python3 scripts/containment_round.py OUT/studies/NAME [--store OUT/store]

Reads the study's run.json, each model's train and evaluate summaries and, where the store
still holds them, the evaluate job's rollouts (rollouts_<split>.h5) and the dataset's split,
and prints one Markdown row per model: the sand leaked through the wall (summed over the
split's rollouts, and the most of one), the mean share of the cavity's sand outside it,
mean and final S_eps, the share of the sand in the cup's cavity at the last frame (the
rollouts' mean against the MPM's), the resting bias and the wall's stiffness (test, valid),
the kept step and the train seconds. The cavity share at the last frame is computed here
from the cup's geometry (scene/cup.{h,cc}: the cavity is rho < outer/2 - wall, wall < z <
height in the cup frame; the cup rotates about X through its pivot, then translates along
Y) and the recorded poses; it needs the store's HDF5 files (not committed), so it is
printed as "-" where they are gone. Needs numpy and h5py (hence /usr/bin/python3).
"""
import argparse
import json
import os
import sys

import h5py
import numpy as np
import yaml


def cavity_share(positions, types, pose, cup):
    """Share of the sand rows of `positions` [N,3] inside the cup's cavity at `pose`."""
    outer = cup["outer_diameter"] / 2
    inner = outer - cup["wall_thickness"]
    origin = np.array([cup["start_x"], cup["start_y"], cup["start_z"]])
    pivot = origin + np.array([0, 0, cup["pivot_height"]])
    theta, shift = float(pose[0]), float(pose[1])
    c, s = np.cos(-theta), np.sin(-theta)
    rotation = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    sand = positions[types == 0]
    at_rest = (sand - (pivot + np.array([0, shift, 0]))) @ rotation.T + pivot
    local = at_rest - origin
    rho = np.hypot(local[:, 0], local[:, 1])
    inside = (rho < inner) & (local[:, 2] > cup["wall_thickness"]) & (local[:, 2] < cup["height"])
    return float(inside.mean())


def final_cavity_shares(rollouts_path, truth_path, cup):
    """(rollouts' mean, MPM's mean) of the last frame's cavity share over a split."""
    model, truth = [], []
    with h5py.File(rollouts_path, "r") as r, h5py.File(truth_path, "r") as t:
        for name in sorted(t.keys()):
            if name not in r:
                continue
            types = np.asarray(t[name]["particle_type"])
            poses = np.asarray(t[name]["cup_pose"])
            predicted = np.asarray(r[name]["position"])
            last = predicted.shape[0] - 1
            model.append(cavity_share(predicted[last], types, poses[last], cup))
            truth_frames = np.asarray(t[name]["position"])
            truth.append(cavity_share(truth_frames[-1], types, poses[-1], cup))
    return (float(np.mean(model)), float(np.mean(truth))) if model else (None, None)


def sand_count(truth_path):
    """The split's sand particles summed over its trajectories (None without the file)."""
    if not os.path.exists(truth_path):
        return None
    with h5py.File(truth_path, "r") as t:
        return int(sum((np.asarray(t[name]["particle_type"]) == 0).sum() for name in t.keys()))


def number(x, digits=4):
    return "-" if x is None else f"{x:.{digits}g}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study")
    parser.add_argument("--store", help="the store, if not the study's out folder's store/")
    args = parser.parse_args()
    study = os.path.abspath(args.study)
    out = os.path.dirname(os.path.dirname(study))
    with open(os.path.join(study, "run.json")) as f:
        record = json.load(f)
    with open(os.path.join(study, "study.yaml")) as f:
        config = yaml.safe_load(f)
    cup = {"outer_diameter": 0.07, "height": 0.10, "wall_thickness": 0.008, "start_x": 0.05, "start_y": 0.10,
           "start_z": 0.21, "pivot_height": 0.10}
    cup.update((config.get("scene") or {}).get("cup") or {})
    dataset = os.path.join(study, "dataset")

    def folder(path):
        return path if os.path.isabs(path) else os.path.join(out, path)

    print("| model | test mean S_eps | valid mean S_eps | final S_eps (test, valid) | leaked, all rollouts "
          "(test, valid) | most leaked (test, valid) | cavity share outside (test, valid) | in the cavity at the "
          "last frame, GNS / MPM (test; valid) | resting bias, g (test, valid) | wall stiffness (test, valid) | "
          "kept step | train s |")
    print("|" + "---|" * 12)
    for model in record["sweep"]["models"]:
        with open(os.path.join(folder(model["evaluate"]), "summary.json")) as f:
            evaluation = json.load(f)
        with open(os.path.join(folder(model["train"]), "summary.json")) as f:
            train = json.load(f)
        splits = {s: evaluation["splits"][s] for s in ("test", "valid")}
        cells = {}
        for s, scores in splits.items():
            per = scores.get("per_trajectory", [])
            cells[s] = {
                "mean": scores.get("mean_sinkhorn"),
                "final": scores.get("final_sinkhorn"),
                "leaked": sum(t.get("leaked", 0) for t in per),
                "most": scores.get("most_leaked"),
                "outside": scores.get("mean_cavity_outside"),
                "bias": scores.get("resting_bias_z_g"),
                "stiffness": scores.get("resting_stiffness"),
            }
            rollouts = os.path.join(folder(model["evaluate"]), f"rollouts_{s}.h5")
            truth = os.path.join(dataset, f"{s}.h5")
            cells[s]["sand"] = sand_count(truth)
            if os.path.exists(rollouts) and os.path.exists(truth):
                cells[s]["cavity"] = final_cavity_shares(rollouts, truth, cup)
            else:
                cells[s]["cavity"] = (None, None)
        t, v = cells["test"], cells["valid"]
        steps_per_epoch = train.get("steps_per_epoch", 0)
        kept = train.get("kept_epoch", 0) * steps_per_epoch
        print(f"| {model['name']} | {number(t['mean'])} | {number(v['mean'])} | {number(t['final'])}, "
              f"{number(v['final'])} | {t['leaked']} of {t['sand'] or '?'}, {v['leaked']} of {v['sand'] or '?'} | {t['most']}, {v['most']} | "
              f"{number(t['outside'], 2)}, {number(v['outside'], 2)} | {number(t['cavity'][0], 2)} / "
              f"{number(t['cavity'][1], 2)}; {number(v['cavity'][0], 2)} / {number(v['cavity'][1], 2)} | "
              f"{number(t['bias'], 2)}, {number(v['bias'], 2)} | {number(t['stiffness'], 2)}, "
              f"{number(v['stiffness'], 2)} | {kept} | {train.get('seconds', 0):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
