#!/usr/bin/python3
"""What a sand particle "sees" of the cup in the GNS's radius graph (models/gns/graph.cc).

    /usr/bin/python3 scripts/containment_graph.py DATASET [--radius 0.015] [--max-neighbours 20]
        [--frames 0,50,100,200] [--split test] [--json OUT.json]

DATASET holds SPLIT.h5 (one group per trajectory: position [T,N,3] in m, particle_type [N]
with 0 sand and 1 cup, cup_pose [T,2]) and metadata.json. For every trajectory and every
requested frame below T it measures:
  1. per sand receiver, its sand and cup senders within R (|d| < R, itself excluded), before
     and after the cap (the graph keeps the max_neighbours nearest senders, the self edge
     included, ties by sender index): histograms of both counts, and how many sand
     particles lost at least one cup neighbour to the cap;
  2. "contact" sand, whose nearest cup particle is within 1.5 sand spacings (spacing = median
     nearest-sand distance at that frame): the distances to its 1st, 2nd and 3rd nearest cup
     particles (median, min, max);
  3. gaps in the wall: triangles (i, j, l) of cup particles with j and l among i's 6 nearest
     cup particles and each among the other's 6 nearest; each centroid's distance to the
     nearest cup particle (median, max), and the fraction of contact sand whose nearest-cup
     distance is below the largest such gap-centre distance (a resting grain no closer to
     the cup than a grain passing through a gap).
Then a summary pooled over all of them. Needs numpy, scipy and h5py (hence /usr/bin/python3).
"""
import argparse
import json
import os
import sys

import h5py
import numpy as np
from scipy.spatial import cKDTree

CONTACT_SPACINGS = 1.5
WALL_K = 6


def stats(x):
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return {"n": 0, "median": None, "min": None, "max": None}
    return {"n": int(x.size), "median": float(np.median(x)), "min": float(x.min()), "max": float(x.max())}


def hist(counts, size=None):
    h = np.bincount(np.asarray(counts, dtype=np.int64), minlength=size or 0)
    return [int(v) for v in h]


def neighbour_counts(pos, is_cup, sand, radius, cap):
    """Per sand receiver: (sand before, cup before, sand after, cup after) sender counts."""
    tree = cKDTree(pos)
    lists = tree.query_ball_point(pos[sand], radius * (1 + 1e-9), return_sorted=False)
    lengths = np.array([len(l) for l in lists], dtype=np.int64)
    senders = np.concatenate([np.asarray(l, dtype=np.int64) for l in lists]) if lengths.sum() else np.zeros(0, np.int64)
    slot = np.repeat(np.arange(sand.size), lengths)  # receiver's index among the sand
    receiver = sand[slot]
    d2 = ((pos[senders] - pos[receiver]) ** 2).sum(axis=1)
    ok = d2 < radius * radius  # as graph.cc: strictly within R, in double
    senders, slot, receiver, d2 = senders[ok], slot[ok], receiver[ok], d2[ok]
    order = np.lexsort((senders, d2, slot))  # per receiver: nearest first, ties by index
    senders, slot, receiver = senders[order], slot[order], receiver[order]
    first = np.searchsorted(slot, np.arange(sand.size))
    rank = np.arange(slot.size) - first[slot]
    kept = rank < cap if cap > 0 else np.ones(slot.size, dtype=bool)
    other = senders != receiver
    cup = is_cup[senders]
    count = lambda m: np.bincount(slot[m], minlength=sand.size)
    return (count(other & ~cup), count(other & cup), count(other & ~cup & kept), count(other & cup & kept))


def wall_triangles(cup_pos):
    """Deduplicated triangles of mutually near cup particles (k = WALL_K nearest)."""
    m = len(cup_pos)
    k = min(WALL_K, m - 1)
    if k < 2:
        return np.zeros((0, 3), dtype=np.int64)
    _, idx = cKDTree(cup_pos).query(cup_pos, k=k + 1)
    nbr = idx[:, 1:].astype(np.int64)
    keys = np.sort((np.repeat(np.arange(m), k) * m + nbr.ravel()))
    a, b = np.triu_indices(k, 1)
    i = np.repeat(np.arange(m), a.size)
    j, l = nbr[:, a].ravel(), nbr[:, b].ravel()
    ok = np.isin(j * m + l, keys, assume_unique=False) & np.isin(l * m + j, keys)
    tri = np.sort(np.stack([i[ok], j[ok], l[ok]], axis=1), axis=1)
    return np.unique(tri, axis=0)


def analyse(pos, types, radius, cap):
    pos = pos.astype(np.float64)
    is_cup = types == 1
    sand, cup = np.flatnonzero(types == 0), np.flatnonzero(is_cup)
    r = {"sand": int(sand.size), "cup": int(cup.size)}
    sb, cb, sa, ca = neighbour_counts(pos, is_cup, sand, radius, cap)
    size = int(max(sb.max(initial=0), cb.max(initial=0))) + 1
    r["hist"] = {"sand_before": hist(sb, size), "cup_before": hist(cb, size),
                 "sand_after": hist(sa, size), "cup_after": hist(ca, size)}
    r["lost_cup"] = int((ca < cb).sum())
    r["sand_with_cup_before"], r["sand_with_cup_after"] = int((cb > 0).sum()), int((ca > 0).sum())
    sand_pos, cup_pos = pos[sand], pos[cup]
    r["spacing"] = float(np.median(cKDTree(sand_pos).query(sand_pos, k=2)[0][:, 1])) if sand.size > 1 else None
    kc = min(3, cup.size)
    if kc == 0 or r["spacing"] is None:
        r.update(contact=0, d_cup=[], gap=stats([]), frac_inside_gap=None, triangles=0)
        return r, np.zeros((0, 3)), np.zeros(0)
    d, _ = cKDTree(cup_pos).query(sand_pos, k=kc)
    d = d.reshape(len(sand), kc)
    contact = d[:, 0] <= CONTACT_SPACINGS * r["spacing"]
    dc = d[contact]
    r["contact"] = int(contact.sum())
    r["d_cup"] = [stats(dc[:, q]) for q in range(kc)]
    tri = wall_triangles(cup_pos)
    r["triangles"] = int(len(tri))
    gap = cKDTree(cup_pos).query(cup_pos[tri].mean(axis=1), k=1)[0] if len(tri) else np.zeros(0)
    r["gap"] = stats(gap)
    r["frac_inside_gap"] = float((dc[:, 0] < gap.max()).mean()) if len(gap) and len(dc) else None
    return r, dc, gap


def fmt_hist(h, most=24):
    """value:count per value, or lo-hi:count in ranges when there are more than `most` values."""
    h = np.asarray(h)
    nz = np.flatnonzero(h)
    mean = float((np.arange(h.size) * h).sum() / max(h.sum(), 1))
    if nz.size <= most:
        return f"mean {mean:5.2f} | " + " ".join(f"{v}:{h[v]}" for v in nz)
    w = -(-(nz[-1] - nz[0] + 1) // 16)
    bins = [(lo, min(lo + w, nz[-1] + 1)) for lo in range(nz[0], nz[-1] + 1, w)]
    return f"mean {mean:5.2f} | " + " ".join(f"{lo}{'' if hi == lo + 1 else f'-{hi-1}'}:{h[lo:hi].sum()}" for lo, hi in bins)


def mm(s):
    return "n=0" if not s["n"] else f"med {s['median']*1e3:.3f} min {s['min']*1e3:.3f} max {s['max']*1e3:.3f} mm"


def report(r, indent="  "):
    for key in ("sand_before", "sand_after", "cup_before", "cup_after"):
        print(f"{indent}{key:11s} {fmt_hist(r['hist'][key])}")
    print(f"{indent}sand with >=1 cup nbr: {r['sand_with_cup_before']} before, {r['sand_with_cup_after']} after;"
          f" lost >=1 cup nbr to the cap: {r['lost_cup']}")
    sp = f"{r['spacing']*1e3:.3f} mm" if r.get("spacing") else "n/a"
    print(f"{indent}contact sand (<= {CONTACT_SPACINGS} x spacing {sp}): {r['contact']}")
    for q, s in enumerate(r["d_cup"]):
        print(f"{indent}  {q+1}{'stndrd'[2*q:2*q+2]} nearest cup: {mm(s)}")
    fr = "n/a" if r["frac_inside_gap"] is None else f"{r['frac_inside_gap']:.3f}"
    print(f"{indent}wall triangles {r['triangles']}: gap-centre to nearest cup {mm(r['gap'])};"
          f" contact sand closer than max gap-centre: {fr}")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset")
    p.add_argument("--radius", type=float, default=0.015)
    p.add_argument("--max-neighbours", type=int, default=20)
    p.add_argument("--frames", default="0,50,100,200")
    p.add_argument("--split", default="test")
    p.add_argument("--json")
    a = p.parse_args()
    frames = [int(f) for f in a.frames.split(",") if f.strip()]
    meta_path = os.path.join(a.dataset, "metadata.json")
    meta = json.load(open(meta_path)) if os.path.exists(meta_path) else {}
    mr = meta.get("default_connectivity_radius")
    print(f"{a.dataset} [{a.split}]: R = {a.radius} m (metadata: {mr}), max_neighbours = {a.max_neighbours}")
    out = {"dataset": a.dataset, "split": a.split, "radius": a.radius, "max_neighbours": a.max_neighbours,
           "metadata_radius": mr, "frames": frames, "records": []}
    dcs, gaps = [], []
    with h5py.File(os.path.join(a.dataset, a.split + ".h5"), "r") as f:
        for name in sorted(f.keys()):
            g = f[name]
            T = g["position"].shape[0]
            for t in [t for t in frames if 0 <= t < T]:
                r, dc, gap = analyse(g["position"][t], g["particle_type"][()], a.radius, a.max_neighbours)
                r.update(trajectory=name, frame=t)
                out["records"].append(r)
                print(f"{name} frame {t}/{T}: {r['sand']} sand, {r['cup']} cup")
                report(r)
                dcs.append(np.pad(dc, ((0, 0), (0, 3 - dc.shape[1])), constant_values=np.nan))
                gaps.append(gap)
    rs = out["records"]
    if not rs:
        sys.exit("no trajectory has any of the requested frames")
    dc, gap = np.concatenate(dcs), np.concatenate(gaps)
    inside = [(d[:, 0] < g.max()).sum() for d, g in zip(dcs, gaps) if len(d) and len(g)]
    spacings = [r["spacing"] for r in rs if r.get("spacing")]
    total = lambda key: sum(r[key] for r in rs)
    s = {"records": len(rs), "sand_frames": total("sand"), "lost_cup": total("lost_cup"),
         "hist": {k: hist(np.concatenate([np.repeat(np.arange(len(r["hist"][k])), r["hist"][k]) for r in rs]))
                  for k in rs[0]["hist"]},
         "sand_with_cup_before": total("sand_with_cup_before"), "sand_with_cup_after": total("sand_with_cup_after"),
         "spacing": float(np.median(spacings)) if spacings else None, "contact": int(len(dc)),
         "d_cup": [stats(dc[:, q][~np.isnan(dc[:, q])]) for q in range(3)], "gap": stats(gap),
         "triangles": total("triangles"),
         "frac_inside_gap": float(sum(inside) / sum(len(d) for d, g in zip(dcs, gaps) if len(d) and len(g)))
         if inside else None,
         "frac_inside_gap_per_frame": stats([r["frac_inside_gap"] for r in rs if r["frac_inside_gap"] is not None])}
    out["summary"] = s
    print(f"SUMMARY over {s['records']} (trajectory, frame) pairs, {s['sand_frames']} sand receivers;"
          f" median spacing {s['spacing']*1e3 if s['spacing'] else float('nan'):.3f} mm")
    report(s)
    fs = s["frac_inside_gap_per_frame"]
    if fs["n"]:
        print(f"  per-frame fraction: med {fs['median']:.3f} min {fs['min']:.3f} max {fs['max']:.3f}")
    if a.json:
        with open(a.json, "w") as fo:
            json.dump(out, fo, indent=1)
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
