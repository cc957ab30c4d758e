"""Tries grain with bad and hostile inputs, one reader at a time, and tallies what happened.

    /usr/bin/python3 scripts/hostile_inputs.py [--grain build/runner/grain] [--study OUT/studies/smoke]

Every input here is wrong. Each must end with exit 2 and a one-line message naming the file,
key or flag (counted "named error"); anything else is counted against grain: a crash (a
signal), a hang (no answer in 60 s, dry runs included), a silent acceptance (exit 0), an
unclear error (another exit code, a message not naming what is wrong, or more than a few lines).
The study is a finished smoke study (scripts/drills.sh makes one in build/drills/ref); its
dataset and base model are the good files the bad ones are made from.
Prints a table per reader (markdown) and exits 1 if any input was not a named error.
"""
import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile

import h5py
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument("--grain", default="build/runner/grain")
parser.add_argument("--study", default="build/drills/ref/studies/smoke")
parser.add_argument("--show", action="store_true", help="print every input's message")
args = parser.parse_args()
grain = os.path.abspath(args.grain)
study_folder = os.path.abspath(args.study)
record = json.load(open(os.path.join(study_folder, "run.json")))
out_folder = os.path.dirname(os.path.dirname(study_folder))
dataset = os.path.realpath(os.path.join(study_folder, "dataset"))
checkpoint = os.path.join(out_folder, record["sweep"]["models"][0]["train"], "model.safetensors")
repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
smoke = os.path.join(repo, "configs/smoke.yaml")
work = tempfile.mkdtemp(prefix="grain-hostile-")
cases = []  # (reader, description, argv, what the message must name)


def path(name):
    return os.path.join(work, name)


def case(reader, description, argv, names):
    cases.append((reader, description, argv, names))


# --- .npy point clouds (grain metric) ---------------------------------------------------------
good = path("good.npy")
np.save(good, np.random.default_rng(1).random((20, 3)))


def npy_raw(name, header, data=b"", version=1):
    text = header
    prefix = 10 if version == 1 else 12
    text += " " * ((64 - (prefix + len(text) + 1) % 64) % 64) + "\n"
    size = struct.pack("<H", len(text)) if version == 1 else struct.pack("<I", len(text))
    with open(path(name), "wb") as f:
        f.write(b"\x93NUMPY" + bytes([version, 0]) + size + text.encode("latin1") + data)
    return path(name)


six = np.arange(6, dtype="<f8").tobytes()
for name, header, data in [
    ("i8.npy", "{'descr': '<i8', 'fortran_order': False, 'shape': (2, 3), }", six),
    ("be.npy", "{'descr': '>f8', 'fortran_order': False, 'shape': (2, 3), }", six),
    ("fortran.npy", "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }", six),
    ("short.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", six[:20]),
    ("trailing.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", six + b"xx"),
    ("huge.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999, 3), }", six),
    ("negative.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (-2, 3), }", six),
    ("junk.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), } junk", six),
    ("int_shape.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (6), }", six),
    ("extra_key.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), 'x': 1}", six),
    ("twice.npy", "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (2, 3)}", six),
    ("struct.npy", "{'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (2,), }", six[:16]),
    ("rank3.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 3), }", six),
    ("dim2.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 2), }", six),
    ("empty.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (0, 3), }", b""),
    ("nan.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }",
     np.array([0, 1, np.nan, 3, 4, 5], "<f8").tobytes()),
    ("inf.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }",
     np.array([0, 1, np.inf, 3, 4, 5], "<f8").tobytes()),
]:
    case("npy", name, ["metric", "sinkhorn", npy_raw(name, header, data), good], [name])
with open(path("version9.npy"), "wb") as f:
    f.write(b"\x93NUMPY\x09\x00" + b"\x00" * 60)
case("npy", "format version 9", ["metric", "sinkhorn", path("version9.npy"), good], ["version9.npy"])
with open(path("header_long.npy"), "wb") as f:
    f.write(b"\x93NUMPY\x01\x00\xff\xff{'descr'")
case("npy", "header longer than the file", ["metric", "sinkhorn", path("header_long.npy"), good],
     ["header_long.npy"])
open(path("text.npy"), "w").write("x,y,z\n1,2,3\n")
case("npy", "a CSV named .npy", ["metric", "sinkhorn", path("text.npy"), good], ["text.npy"])
open(path("zero.npy"), "w").close()
case("npy", "an empty file", ["metric", "sinkhorn", path("zero.npy"), good], ["zero.npy"])
os.mkdir(path("folder.npy"))
case("npy", "a folder", ["metric", "sinkhorn", path("folder.npy"), good], ["folder.npy"])
case("npy", "no such file", ["metric", "sinkhorn", path("missing.npy"), good], ["missing.npy"])


# --- HDF5 splits (grain rollout / evaluate on a dataset folder) --------------------------------
def dataset_with(name, writer):
    folder = path(name)
    os.mkdir(folder)
    shutil.copy(os.path.join(dataset, "metadata.json"), folder)
    for split in ("train", "valid", "test", "targets"):
        shutil.copy(os.path.join(dataset, split + ".h5"), folder)
    writer(os.path.join(folder, "test.h5"))
    return folder


def h5(build):
    def write(target):
        with h5py.File(target, "w") as f:
            build(f)
    return write


def truncate(target):
    data = open(target, "rb").read()
    open(target, "wb").write(data[: len(data) // 2])


def garbage(target):
    open(target, "wb").write(b"\x89HDF\r\n\x1a\n" + os.urandom(4000))


def group(f, position, types=None, pose=None):
    g = f.create_group("00000")
    if position is not None:
        g["position"] = position
    if types is not None:
        g["particle_type"] = types
    if pose is not None:
        g["cup_pose"] = pose


rng = np.random.default_rng(2)
split_cases = [
    ("cut in half", truncate),
    ("HDF5 signature then noise", garbage),
    ("zero particles", h5(lambda f: group(f, np.zeros((300, 0, 3), "f4"), np.zeros(0, "i4")))),
    ("zero frames", h5(lambda f: group(f, np.zeros((0, 5, 3), "f4"), np.zeros(5, "i4")))),
    ("a NaN coordinate", h5(lambda f: group(f, np.full((300, 5, 3), np.nan, "f4"), np.zeros(5, "i4")))),
    ("position of rank 2", h5(lambda f: group(f, np.zeros((300, 15), "f4"), np.zeros(5, "i4")))),
    ("position [T,N,2]", h5(lambda f: group(f, np.zeros((300, 5, 2), "f4"), np.zeros(5, "i4")))),
    ("no particle_type", h5(lambda f: group(f, np.zeros((300, 5, 3), "f4")))),
    ("particle_type of another N", h5(lambda f: group(f, np.zeros((300, 5, 3), "f4"), np.zeros(4, "i4")))),
    ("cup_pose [T,3]", h5(lambda f: group(f, np.zeros((300, 5, 3), "f4"), np.zeros(5, "i4"),
                                          np.zeros((300, 3), "f4")))),
    ("no position", h5(lambda f: group(f, None, np.zeros(5, "i4")))),
    ("a shape of 6e12 values, unwritten",
     h5(lambda f: f.create_group("00000").create_dataset("position", shape=(10**6, 2 * 10**6, 3), dtype="f4"))),
    ("a string dataset", h5(lambda f: group(f, np.array([b"abc"] * 3), np.zeros(5, "i4")))),
    ("position a group", h5(lambda f: f.create_group("00000").create_group("position"))),
    ("00000 a dataset", h5(lambda f: f.create_dataset("00000", data=np.zeros(3)))),
    ("an empty split", h5(lambda f: None)),
    ("a corrupt local heap (libhdf5 crashes on it)",
     lambda target: shutil.copy(os.path.join(repo, "tests/data/hdf5/corrupt_heap.h5"), target)),
]
for description, writer in split_cases:
    folder = dataset_with("split_" + str(len(cases)), writer)
    case("HDF5 split", description,
         ["rollout", checkpoint, folder, "--split", "test", "--out", path("r%d.h5" % len(cases))], ["test.h5"])

# --- metadata.json (grain evaluate on a dataset folder) ---------------------------------------
metadata = json.load(open(os.path.join(dataset, "metadata.json")))


def with_metadata(name, change):
    folder = dataset_with("meta_" + name, lambda target: None)
    value = json.loads(json.dumps(metadata))
    text = change(value)
    open(os.path.join(folder, "metadata.json"), "w").write(text if isinstance(text, str) else json.dumps(value))
    return folder


def set_key(key, v):
    def change(value):
        value[key] = v
    return change


def drop(key):
    return lambda value: value.pop(key)


for name, change in [
    ("not JSON", lambda v: "{bounds: oops"),
    ("a JSON list", lambda v: "[1, 2, 3]"),
    ("empty", lambda v: ""),
    ("vel_std zero", set_key("vel_std", [0, 0, 0])),
    ("acc_std negative", set_key("acc_std", [-1, 1, 1])),
    ("vel_std of 2 numbers", set_key("vel_std", [1, 1])),
    ("vel_mean a string", set_key("vel_mean", "fast")),
    ("bounds reversed", set_key("bounds", [[0, 1], [1, 0], [0, 1]])),
    ("bounds empty axis", set_key("bounds", [[0, 1], [0.5, 0.5], [0, 1]])),
    ("bounds of 2 axes", set_key("bounds", [[0, 1], [0, 1]])),
    ("radius 0", set_key("default_connectivity_radius", 0)),
    ("radius negative", set_key("default_connectivity_radius", -0.01)),
    ("no dt", drop("dt")),
    ("dim a string", set_key("dim", "three")),
    ("no bounds", drop("bounds")),
]:
    folder = with_metadata(name.replace(" ", "_"), change)
    case("metadata.json", name, ["evaluate", checkpoint, folder, "--out", path("m%d" % len(cases))],
         ["metadata.json"])
folder = dataset_with("no_metadata", lambda target: None)
os.remove(os.path.join(folder, "metadata.json"))
case("metadata.json", "missing", ["evaluate", checkpoint, folder, "--out", path("m_none")], ["metadata.json"])


# --- safetensors checkpoints (grain rollout) -------------------------------------------------
def safetensors(name, header, data=b""):
    text = header.encode() if isinstance(header, str) else header
    with open(path(name), "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + data)
    return path(name)


raw = open(checkpoint, "rb").read()
(length,) = struct.unpack("<Q", raw[:8])
real_header = json.loads(raw[8:8 + length])
for name, header, data in [
    ("header not JSON", "{oops", b""),
    ("header a list", "[1]", b""),
    ("entry a number", '{"w": 5}', b""),
    ("no dtype", '{"w": {"shape": [1], "data_offsets": [0, 4]}}', b"\0" * 4),
    ("dtype F16", '{"w": {"dtype": "F16", "shape": [2], "data_offsets": [0, 4]}}', b"\0" * 4),
    ("negative shape", '{"w": {"dtype": "F32", "shape": [-1], "data_offsets": [0, 4]}}', b"\0" * 4),
    ("shape a string", '{"w": {"dtype": "F32", "shape": "x", "data_offsets": [0, 4]}}', b"\0" * 4),
    ("range past the file", '{"w": {"dtype": "F32", "shape": [100], "data_offsets": [0, 400]}}', b"\0" * 4),
    ("range wrapping 2^64",
     '{"w": {"dtype": "F32", "shape": [16], "data_offsets": [18446744073709551552, 0]}}', b"\0" * 64),
    ("shape overflowing", '{"w": {"dtype": "F32", "shape": [4294967296, 4294967296, 16], '
     '"data_offsets": [0, 0]}}', b""),
    ("metadata not strings", '{"__metadata__": {"grain.model": 5}}', b""),
    ("no model config", '{"__metadata__": {}}', b""),
]:
    case("safetensors", name, ["rollout", safetensors(name.replace(" ", "_") + ".safetensors", header, data),
                               dataset, "--out", path("s%d.h5" % len(cases))], ["safetensors"])
with open(path("length_huge.safetensors"), "wb") as f:
    f.write(struct.pack("<Q", 2**63) + b"{}")
case("safetensors", "header length 2^63", ["rollout", path("length_huge.safetensors"), dataset, "--out",
                                           path("s_huge.h5")], ["length_huge.safetensors"])
cut = dict(real_header)
name = sorted(k for k in cut if k != "__metadata__")[0]
del cut[name]
case("safetensors", "a tensor missing",
     ["rollout", safetensors("missing_tensor.safetensors", json.dumps(cut), raw[8 + length:]), dataset, "--out",
      path("s_missing.h5")], ["missing_tensor.safetensors"])
meta = dict(real_header)
meta["__metadata__"] = dict(meta["__metadata__"])
key = [k for k in meta["__metadata__"] if "model" in k][0]
meta["__metadata__"][key] = "latent: [oops"
case("safetensors", "model config not YAML",
     ["rollout", safetensors("bad_config.safetensors", json.dumps(meta), raw[8 + length:]), dataset, "--out",
      path("s_config.h5")], ["bad_config.safetensors"])


# --- study YAML (grain run --dry-run) --------------------------------------------------------
def study(name, text):
    open(path(name), "w").write(text)
    return path(name)


base = open(smoke).read()
yaml_cases = [
    ("empty", ""),
    ("only comments", "# nothing\n"),
    ("a list", "- 1\n- 2\n"),
    ("a stray comma", "# x\n ,K in {1}\n"),
    ("two documents", "name: a\n---\nname: b\n"),
    ("tab indentation", "name: a\nsimulator:\n\tdx: 0.01\n"),
    ("unclosed flow", "name: a\nscene: {cup: {particle_spacing: 0.01}\n"),
    ("duplicate key", "name: a\nname: b\n"),
    ("unknown section", "name: a\nsimulater: {dx: 0.01}\n"),
    ("unknown key", "name: a\nsimulator: {dxx: 0.01}\n"),
    ("a string for a number", "name: a\nsimulator: {dx: small}\n"),
    ("a NaN dx", "name: a\nsimulator: {dx: .nan}\n"),
    ("dx negative", "name: a\nsimulator: {dx: -0.01}\n"),
    ("dx 1e-9", "name: a\nsimulator: {dx: 1.0e-9}\n"),
    ("dt 1e-300", "name: a\nsimulator: {dt: 1.0e-300}\n"),
    ("frames 2^31-1", "name: a\nsimulator: {frames: 2147483647}\n"),
    ("frames 2^31", "name: a\nsimulator: {frames: 2147483648}\n"),
    ("per_family 1e8", "name: a\ndataset: {per_family: 100000000}\n"),
    ("per_family negative", "name: a\ndataset: {per_family: -1}\n"),
    ("cup spacing 1e-7", "name: a\nscene: {cup: {particle_spacing: 1.0e-7}}\n"),
    ("no training trajectories", "name: a\ndataset: {per_family: 0, noise_only: 0, no_cup: 0}\n"),
    ("name with a newline", 'name: "a\\nb"\n'),
    ("name with ESC", 'name: "a\\eb"\n'),
    ("name with NUL", 'name: "a\\0b"\n'),
    ("name ..", "name: ..\n"),
    ("name with a slash", "name: a/b\n"),
    ("grid of 10^6 points", "name: a\nsweep:\n  mode: grid\n  axes:\n    train.steps: [%s]\n    train.seed: [%s]\n"
     % (",".join(str(i) for i in range(1, 1001)), ",".join(str(i) for i in range(1, 1001)))),
    ("sweep mode unknown", "name: a\nsweep: {mode: random}\n"),
    ("sweep axis not a list", "name: a\nsweep: {axes: {model.K: 4}}\n"),
    ("sweep axis unknown key", "name: a\nsweep: {axes: {model.KK: [1, 2]}}\n"),
    ("sweep axis bad value", "name: a\nsweep: {axes: {model.K: [1, -2]}}\n"),
    ("no valid or test with a sweep", "name: a\ndataset: {valid: 0, test: 0}\nsweep: {axes: {model.K: [1]}}\n"),
    ("fill height 0", "name: a\nsimulator: {fill_height: 0}\n"),
    ("a YAML anchor loop", "name: &a a\nsimulator: *a\n"),
    ("deep nesting", "name: a\nx: " + "[" * 5000 + "]" * 5000 + "\n"),
]
for description, text in yaml_cases:
    case("study YAML", description,
         ["run", study("study%d.yaml" % len(cases), text), "--out", path("out"), "--dry-run"],
         ["study%d.yaml" % len(cases)])
case("study YAML", "no such file", ["run", path("missing.yaml"), "--dry-run"], ["missing.yaml"])

# --- command line -----------------------------------------------------------------------------
open(path("a_file"), "w").write("x")
for description, argv, names in [
    ("--threads 0", ["--threads", "0", "metric", "sinkhorn", good, good], ["--threads"]),
    ("--threads 100000", ["--threads", "100000", "metric", "sinkhorn", good, good], ["--threads"]),
    ("--force an unknown stage", ["run", smoke, "--force", "simulat", "--dry-run"], ["simulat"]),
    ("--set without =", ["run", smoke, "--set", "simulator.dx", "--dry-run"], ["simulator.dx"]),
    ("--set an unknown key", ["run", smoke, "--set", "simulator.dxx=1", "--dry-run"], ["simulator.dxx"]),
    ("--set a bad value", ["run", smoke, "--set", "simulator.dx=abc", "--dry-run"], ["simulator.dx"]),
    ("--set into a value", ["run", smoke, "--set", "name.x=1", "--dry-run"], ["name"]),
    ("--out a file", ["run", smoke, "--out", path("a_file")], ["a_file"]),
    ("--out under a file", ["run", smoke, "--out", path("a_file") + "/x"], ["a_file"]),
    ("--out read-only", ["run", smoke, "--out", "/proc/grain"], ["/proc/grain"]),
    ("plan --seed -1", ["plan", dataset, "--study", smoke, "--dynamics", "mpm", "--seed", "-1", "--out", path("p1")], ["--seed"]),
    ("plan --start nan", ["plan", dataset, "--study", smoke, "--dynamics", "mpm", "--start", "nan,0,0,0,0,0,0,0,0,0,0,0",
                          "--out", path("p2")], ["--start"]),
    ("render --frame -5", ["render", os.path.join(dataset, "test.h5"), "--frame", "-5", "--out",
                           path("f.png")], ["--frame"]),
    ("rollout --index 99", ["rollout", checkpoint, dataset, "--index", "99", "--out", path("i.h5")], ["--index"]),
    ("rollout --split nope", ["rollout", checkpoint, dataset, "--split", "nope", "--out", path("n.h5")],
     ["nope"]),
    ("metric unknown", ["metric", "wasserstein9", good, good], ["wasserstein9"]),
    ("report of no study", ["report", work], ["run.json"]),
    ("compare with no study", ["compare", work, work, "--out", path("c")], ["run.json"]),
    ("unknown subcommand", ["frobnicate"], ["frobnicate"]),
]:
    case("command line", description, argv, names)

# --- run them --------------------------------------------------------------------------------
env = dict(os.environ, OMP_NUM_THREADS="1")
results = {}
problems = []
for reader, description, argv, names in cases:
    try:
        done = subprocess.run([grain] + argv, capture_output=True, text=True, errors="replace", timeout=60, env=env,
                              cwd=work)
        code, err = done.returncode, done.stderr.strip()
        if code < 0:
            verdict = "crash"
        elif code == 0:
            verdict = "accepted"
        elif code == 2 and any(n in err for n in names) and len(err.splitlines()) <= 3:
            verdict = "named error"
        else:
            verdict = "unclear error"
    except subprocess.TimeoutExpired:
        code, err, verdict = None, "", "hang"
    if args.show:
        print("%s | %s | %s: %s" % (reader, description, verdict, err.splitlines()[-1][:220] if err else ""))
    results.setdefault(reader, {}).setdefault(verdict, 0)
    results[reader][verdict] += 1
    if verdict != "named error":
        problems.append((reader, description, verdict, code, err.splitlines()[-1] if err else ""))

kinds = ["named error", "unclear error", "accepted", "crash", "hang"]
print("| reader | inputs | " + " | ".join(kinds) + " |")
print("|---|---:|" + "---:|" * len(kinds))
for reader in dict.fromkeys(c[0] for c in cases):
    counts = results[reader]
    print("| %s | %d | %s |" % (reader, sum(counts.values()), " | ".join(str(counts.get(k, 0)) for k in kinds)))
total = {k: sum(r.get(k, 0) for r in results.values()) for k in kinds}
print("| all | %d | %s |" % (len(cases), " | ".join(str(total[k]) for k in kinds)))
for reader, description, verdict, code, line in problems:
    print("  %s: %s: %s (exit %s): %s" % (reader, description, verdict, code, line[:160]))
shutil.rmtree(work, ignore_errors=True)
sys.exit(1 if problems else 0)
