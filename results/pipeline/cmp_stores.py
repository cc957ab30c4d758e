# Compares every JSON file of two out folders' stores, timings, provenance and paths left out.
# usage: /usr/bin/python3 cmp_stores.py OUT_A OUT_B
import json, sys, os, re
a, b = sys.argv[1], sys.argv[2]
SKIP = re.compile(r"second|speedup|time|provenance|steps_per|eta|started|finished|host|commit|date|rate$|^timings$")
def norm(x, root):
    if isinstance(x, dict):
        return {k: norm(v, root) for k, v in x.items() if not SKIP.search(k)}
    if isinstance(x, list):
        return [norm(v, root) for v in x]
    if isinstance(x, str):
        return x.replace(root, "ROOT")
    return x
bad = 0; n = 0
for dp, dn, fn in os.walk(os.path.join(a, "store")):
    for f in fn:
        if not f.endswith(".json"): continue
        pa = os.path.join(dp, f); rel = os.path.relpath(pa, a); pb = os.path.join(b, rel)
        if "/.tmp" in pa or "/resume/" in pa: continue
        n += 1
        if not os.path.exists(pb): print("missing", rel); bad += 1; continue
        ja = norm(json.load(open(pa)), a); jb = norm(json.load(open(pb)), b)
        if ja != jb: print("differs", rel); bad += 1
print(f"{n} json files, {bad} differ (timings, provenance and paths ignored)")
