"""Tries grain with bad and hostile inputs, one reader at a time, and tallies what happened.

    /usr/bin/python3 scripts/hostile_inputs.py [--grain build/runner/grain] [--study OUT/studies/smoke]

Every input here is wrong, or (a few) right in a way grain once got wrong. A wrong one must end
with exit 2 and a message of at most three lines naming the file, key or flag (counted "named
error"); a right one must give the result its check describes ("correct result"). Anything
else is counted against grain: a crash (a signal), a hang (no answer in 60 s, dry runs
included), an internal error (exit 3: a fault of grain's, never of the input), a silent
acceptance (exit 0 on a wrong input), an unclear error (another exit code, a message not naming
what is wrong, or more than a few lines).
The study is a finished smoke study (scripts/drills.sh makes one in build/drills/ref); its
dataset and base model are the good files the bad ones are made from.
Prints a table per reader (markdown) and exits 1 if any input was not a named error.
"""
import argparse
import json
import os
import resource
import signal
import shutil
import struct
import subprocess
import sys
import tempfile
import time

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
cases = []  # (reader, description, argv, what the message must name, check, environment, limits)


def path(name):
    return os.path.join(work, name)


def case(reader, description, argv, names, check=None, env=None, file_limit=None):
    """`check(code, err)`: for an input grain must take, None when the result is right, else what
    is wrong. `env`: variables over the battery's own. `file_limit`: bytes a file may grow to (writes
    past it fail, as on a full disk)."""
    cases.append((reader, description, argv, names, check, env or {}, file_limit))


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
    # Options past a physical upper bound (issue 37: they trained or planned, stored ok).
    ("plan --start 1e300", ["plan", dataset, "--study", smoke, "--dynamics", "mpm", "--start",
                            "1e300,0,0,0,0,0,0,0,0,0,0,0", "--out", path("p3")], ["--start value 1 is 1e+300"]),
    ("train.noise_std 1e9", ["run", smoke, "--set", "sweep.base.train.noise_std=1e9", "--dry-run"],
     ["train.noise_std"]),
    ("train.offset_std 1e9", ["run", smoke, "--set", "sweep.base.train.offset_std=1e9", "--dry-run"],
     ["train.offset_std"]),
    ("train.cup_weight 1e300", ["run", smoke, "--set", "sweep.base.train.cup_weight=1e300", "--dry-run"],
     ["train.cup_weight"]),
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

# --- the second pass (issue 25): state and checkpoint digests, dataset content, outputs, -----
# --- scheduler commands, batch flags, compare, messages, environment --------------------------
MASK = (1 << 64) - 1


def fnv1a(chunks):
    h = 14695981039346656037
    for chunk in chunks:
        for byte in chunk:
            h = ((h ^ byte) * 1099511628211) & MASK
    return "fnv1a64:%016x" % h


def read_safetensors(name):
    raw = open(name, "rb").read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    metadata = dict(header.pop("__metadata__", {}))
    metadata.pop("grain.digest", None)
    tensors = {k: (v["shape"], raw[8 + n + v["data_offsets"][0]: 8 + n + v["data_offsets"][1]])
               for k, v in header.items()}
    return metadata, tensors


def write_safetensors(name, metadata, tensors):
    """As grain writes it, with the digest of formats/safetensors.h (a tool that knows it)."""
    def sized(text):
        b = text.encode()
        return [struct.pack("<Q", len(b)), b]
    chunks = []
    for key in sorted(metadata):
        chunks += sized(key) + sized(metadata[key])
    for key in sorted(tensors):
        shape, data = tensors[key]
        chunks += sized(key) + [struct.pack("<Q", len(shape)), struct.pack("<%dq" % len(shape), *shape), data]
    header = {"__metadata__": dict(metadata, **{"grain.digest": fnv1a(chunks)})}
    offset = 0
    for key in sorted(tensors):
        shape, data = tensors[key]
        header[key] = {"dtype": "F32", "shape": shape, "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
    text = json.dumps(header, separators=(",", ":"))
    text += " " * ((8 - len(text) % 8) % 8)
    with open(name, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text.encode() + b"".join(tensors[k][1] for k in sorted(tensors)))
    return name


def flipped(source, name, at):
    data = bytearray(open(source, "rb").read())
    at = at if at >= 0 else len(data) + at
    data[at] ^= 1 << (at % 8)
    open(path(name), "wb").write(bytes(data))
    return path(name)


# --- GNS checkpoints: one bit flipped, and normalisation a tool wrote with a valid digest -------
meta, tensors = read_safetensors(checkpoint)
(header_length,) = struct.unpack("<Q", open(checkpoint, "rb").read()[:8])
for description, at in [("a bit of the header length flipped", 1), ("a bit of the header flipped", 40),
                        ("a bit of the metadata flipped", header_length // 2),
                        ("a bit of the first tensor flipped", 8 + header_length + 5),
                        ("a bit of the last tensor flipped", -3)]:
    case("checkpoint content", description,
         ["rollout", flipped(checkpoint, "flip%d.safetensors" % len(cases), at), dataset, "--out",
          path("c%d.h5" % len(cases))], ["flip%d.safetensors" % len(cases)])
norm = json.loads(meta["grain.normalisation"])
for description, key, value, names in [
        ("vel_std 0", "vel_std", [0.0, norm["vel_std"][1], norm["vel_std"][2]], ["vel_std[0]"]),
        ("acc_std negative", "acc_std", [norm["acc_std"][0], -1e-4, norm["acc_std"][2]], ["acc_std[1]"]),
        ("bounds equal", "upper", [norm["lower"][0], norm["upper"][1], norm["upper"][2]], ["upper[0]"])]:
    changed = dict(meta, **{"grain.normalisation": json.dumps(dict(norm, **{key: value}))})
    case("checkpoint content", description + " (valid digest)",
         ["rollout", write_safetensors(path("norm%d.safetensors" % len(cases)), changed, tensors), dataset, "--out",
          path("c%d.h5" % len(cases))], names)
network = json.loads(meta["grain.network"])
changed = dict(meta, **{"grain.network": json.dumps(dict(network, K=network["K"] + 3))})
case("checkpoint content", "grain.network contradicting grain.model (valid digest)",
     ["evaluate", write_safetensors(path("net.safetensors"), changed, tensors), dataset, "--out", path("c_net")],
     ["grain.network's K"])
no_digest = dict(meta)
raw_ckpt = open(checkpoint, "rb").read()
hdr = json.loads(raw_ckpt[8:8 + header_length])
hdr["__metadata__"].pop("grain.digest", None)
hdr["__metadata__"]["grain.format"] = "gns-checkpoint-2"  # the current format, whose digest is required
text = json.dumps(hdr, separators=(",", ":"))
text += " " * ((8 - len(text) % 8) % 8)
open(path("stripped.safetensors"), "wb").write(struct.pack("<Q", len(text)) + text.encode() +
                                               raw_ckpt[8 + header_length:])
case("checkpoint content", "the digest removed", ["rollout", path("stripped.safetensors"), dataset, "--out",
                                                  path("c_stripped.h5")], ["without its grain.digest"])

# --- training states (grain train --resume): a killed train's state, damaged and forged -------
point = path("point.yaml")
open(point, "w").write("model: {K: 1, C: 2, latent: 8, hidden: 8}\n"
                       "train: {steps: 400, steps_per_epoch: 20, checkpoint_every: 2, validate_every: 100}\n")
killed_out = path("killed")
process = subprocess.Popen([grain, "train", dataset, "--config", point, "--out", killed_out],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=work,
                           env=dict(os.environ, OMP_NUM_THREADS="1"))
state_file = os.path.join("%s.tmp.%d" % (killed_out, process.pid), "resume", "state.safetensors")
for _ in range(3000):
    if os.path.exists(state_file) or process.poll() is not None:
        break
    time.sleep(0.01)
time.sleep(0.05)  # past its atomic rename
process.kill()
process.wait()
if os.path.exists(state_file):
    state = path("state.safetensors")
    shutil.copy(state_file, state)
    (state_header,) = struct.unpack("<Q", open(state, "rb").read()[:8])
    for description, at in [("a bit of the header flipped", 30), ("a bit of grain.state flipped", state_header // 2),
                            ("a mantissa bit of a weight flipped", 8 + state_header + 1),
                            ("a bit of Adam's moments flipped", -7)]:
        case("training state", description,
             ["train", dataset, "--config", point, "--resume", flipped(state, "sflip%d.safetensors" % len(cases), at),
              "--out", path("t%d" % len(cases))], ["sflip%d.safetensors" % len(cases)])
    smeta, stensors = read_safetensors(state)
    fields = json.loads(smeta["grain.state"])
    for description, change, names in [
            ("step 10^9 (valid digest)", {"step": 10**9}, ["step is 1000000000"]),
            ("adam_steps not the step (valid digest)", {"adam_steps": fields["adam_steps"] + 3}, ["adam_steps"]),
            ("a generator that does not parse (valid digest)", {"generator": "12 x"}, ["generator"]),
            ("a status of failed (valid digest)", {"status": "failed"}, ["status is failed"])]:
        forged = dict(smeta, **{"grain.state": json.dumps(dict(fields, **change))})
        case("training state", description,
             ["train", dataset, "--config", point, "--resume",
              write_safetensors(path("forged%d.safetensors" % len(cases)), forged, stensors), "--out",
              path("t%d" % len(cases))], names)
    case("training state", "a model checkpoint given as the state",
         ["train", dataset, "--config", point, "--resume", checkpoint, "--out", path("t_ckpt")],
         ["not a grain training state"])

    def resumed_and_cleaned(code, err):
        if code != 0:
            return "the resumed train failed (exit %d)" % code
        if os.path.exists(os.path.dirname(os.path.dirname(state_file))):
            return "the killed run's %s is left behind" % os.path.dirname(os.path.dirname(state_file))
        if "resumed from the training state" not in err:
            return "not resumed"
        return None
    case("training state", "resumed from the killed run's folder, which is then removed",
         ["train", dataset, "--config", point, "--resume", os.path.dirname(os.path.dirname(state_file)),
          "--out", killed_out], [], check=resumed_and_cleaned)
else:
    print("hostile_inputs: the killed train left no state (it ended first); its cases are not run")
case("training state", "--resume ''", ["train", dataset, "--config", point, "--resume", "", "--out", path("t_e")],
     ["--resume"])


# --- dataset content (grain rollout on a dataset folder) -------------------------------------
def modified_split(name, change, split="test"):
    folder = dataset_with("content_" + name, lambda target: None)
    target = os.path.join(folder, split + ".h5")
    with h5py.File(target, "r+") as f:
        change(f)
    return folder


def set_data(key, edit, group_name="00000"):
    def change(f):
        data = f[group_name][key][()]
        data = edit(data)
        del f[group_name][key]
        f[group_name][key] = data
    return change


def at_cup(data, value):
    data = data.astype("f4")
    data[5, 0] = value
    return data


with h5py.File(os.path.join(dataset, "test.h5"), "r") as f:
    types = f["00000"]["particle_type"][()]
    cup_index, sand_particle = int(np.argmax(types == 1)), int(np.argmax(types == 0))
content_cases = [
    ("a NaN cup rotation", set_data("cup_pose", lambda d: at_cup(d, np.nan)), ["cup_pose[5][0]"]),
    ("an infinite cup rotation", set_data("cup_pose", lambda d: at_cup(d, np.inf)), ["cup_pose[5][0]"]),
    ("a cup rotation of 10^6 rad", set_data("cup_pose", lambda d: at_cup(d, 1e6)), ["cup_pose[5][0]"]),
    ("a cup translation of 10^6 m",
     set_data("cup_pose", lambda d: np.concatenate([d[:, :1], np.full_like(d[:, 1:], 1e6)], 1)), ["cup_pose[0][1]"]),
    ("particle type 2", set_data("particle_type", lambda d: np.where(np.arange(len(d)) == 3, 2, d).astype("i4")),
     ["particle_type[3] is 2"]),
    ("particle type -1", set_data("particle_type", lambda d: np.where(np.arange(len(d)) == 3, -1, d).astype("i4")),
     ["particle_type[3] is -1"]),
    ("particle type 7", set_data("particle_type", lambda d: np.full_like(d, 7)), ["particle_type[0] is 7"]),
    ("particle types stored as floats", set_data("particle_type", lambda d: d.astype("f4") + 0.25),
     ["must hold integers"]),
    ("every particle rigid", set_data("particle_type", lambda d: np.ones_like(d)), ["holds no sand"]),
    ("a cup particle 1 km away for a frame",
     set_data("position", lambda d: (d.__setitem__((7, cup_index, 0), 1000.0), d)[1]), ["at frame 7"]),
    ("sand at z = 1e30", set_data("position", lambda d: (d.__setitem__((9, sand_particle, 2), 1e30), d)[1]),
     ["at frame 9"]),
    ("groups named trajectory_0, ...",
     lambda f: [f.move(name, "trajectory_%d" % k) for k, name in enumerate(sorted(f.keys()))], ["is not one"]),
]
for description, change, names in content_cases:
    folder = modified_split(str(len(cases)), change)
    case("dataset content", description,
         ["rollout", checkpoint, folder, "--split", "test", "--out", path("d%d.h5" % len(cases))], names)
    # render reads a dataset's split with the same checks (issue 37: it drew a cup 1 km away)
    case("dataset content", description + ", rendered",
         ["render", folder, "--out", path("d%d.png" % len(cases))], names)
for description, key, value, names in [
        ("trajectory counts of 99", "trajectories", {"train": 99, "valid": 99, "test": 99, "targets": 99},
         ["'trajectories.test' is 99"]),
        ("sequence_length 5 for longer trajectories", "sequence_length", 5, ["sequence_length is 5"]),
        ("dt 0", "dt", 0, ["'dt' is 0"]),
        ("dim 2", "dim", 2, ["'dim' is 2"])]:
    folder = with_metadata("content_" + key, set_key(key, value))
    case("dataset content", description,
         ["rollout", checkpoint, folder, "--split", "test", "--out", path("d%d.h5" % len(cases))], names + ["metadata"])


# --- outputs that do not reach the disk ---------------------------------------------------------
def nothing_left(name):
    def check(code, err):
        if code == 0:
            return "exit 0 with the write failing"
        if os.path.exists(path(name)):
            return "%s was left (%d bytes)" % (name, os.path.getsize(path(name)))
        left = [f for f in os.listdir(work) if f.startswith(name + ".tmp")]
        if left:
            return "%s was left" % left[0]
        return None if name in err else "the message does not name %s" % name
    return check


# HDF5 outputs past a file-size limit (issue 37): a named error and a clean exit (HDF5 once kept
# the file whose close failed open, and crashed flushing it at exit).
case("outputs", "a rollout's HDF5 when writes fail past 4 KiB",
     ["rollout", checkpoint, dataset, "--out", path("cut_rollout.h5")], [], check=nothing_left("cut_rollout.h5"),
     file_limit=4096)
case("outputs", "an evaluation's rollouts when writes fail past 4 KiB",
     ["evaluate", checkpoint, dataset, "--out", path("cut_evaluation")], [], check=nothing_left("cut_evaluation"),
     file_limit=4096)
# Standard output into a full device (issue 37): every command's, not only those that checked.
for description, command in [("the dry run's table", "run %s --dry-run --out %s" % (smoke, path("dry"))),
                             ("the study's status", "status %s" % study_folder)]:
    case("outputs", description + " into a full device", "%s %s > /dev/full" % (grain, command),
         ["standard output: cannot write"])
case("outputs", "a PNG when writes fail past 4 KiB",
     ["render", os.path.join(dataset, "test.h5"), "--out", path("cut.png")], [], check=nothing_left("cut.png"),
     file_limit=4096)


def render_copy():
    """An out folder whose store links every stage of the study's but render, which holds all its
    jobs but the first: `grain job` then renders that one into a store of this battery's own."""
    out = path("render_out")
    os.makedirs(os.path.join(out, "studies"))
    shutil.copytree(study_folder, os.path.join(out, "studies", "smoke"), symlinks=True)
    store = os.path.join(out, "store")
    os.mkdir(store)
    for stage_name in os.listdir(os.path.join(out_folder, "store")):
        source = os.path.join(out_folder, "store", stage_name)
        if stage_name != "render":
            os.symlink(source, os.path.join(store, stage_name))
    os.mkdir(os.path.join(store, "render"))
    jobs = sorted(n for n in os.listdir(os.path.join(out_folder, "store", "render")) if not n.startswith("."))
    for job in jobs[1:]:
        shutil.copytree(os.path.join(out_folder, "store", "render", job), os.path.join(store, "render", job))
    return os.path.join(out, "studies", "smoke"), os.path.join(store, "render", jobs[0]), jobs[0]


render_study, render_job, render_hash = render_copy()


def render_not_stored(code, err):
    if code == 0:
        return "exit 0 with the writes failing"
    if os.path.exists(os.path.join(render_job, "summary.json")):
        return "the render job was stored as complete"
    # The failed write named by its file in the job's folder (a PNG or the video, whichever failed first).
    return None if (render_hash in err and "not stored" in err) else "the message names no file of the job"


case("outputs", "a render job when writes fail past 16 KiB", ["job", render_study, "render", render_hash], [],
     check=render_not_stored, file_limit=16384)

# --- scheduler commands that never answer -------------------------------------------------------
hang_bin = path("hang_bin")
os.mkdir(hang_bin)
for command_name in ("sbatch", "squeue", "scancel", "qsub", "qstat", "qdel"):
    open(os.path.join(hang_bin, command_name), "w").write("#!/bin/sh\nsleep 600\n")
    os.chmod(os.path.join(hang_bin, command_name), 0o755)
tiny = ["--set", "dataset.per_family=1", "--set", "dataset.noise_only=0", "--set", "dataset.no_cup=0"]
for executor_name, command_name in (("slurm", "sbatch"), ("gridengine", "qsub")):
    case("scheduler commands", command_name + " never answers",
         ["run", smoke, "--out", path("hang_" + executor_name), "--executor", executor_name, "--set",
          "executor.command_timeout=2"] + tiny, ["did not answer within 2 s"],
         env={"PATH": hang_bin + ":" + os.environ["PATH"]})

# --- batch flags ----------------------------------------------------------------------------------
for description, flags, names in [
        ("--executor ''", ["--executor", ""], ["--executor"]),
        ("--time-factor nan", ["--executor", "slurm", "--time-factor", "nan"], ["--time-factor"]),
        ("--time-factor inf", ["--executor", "slurm", "--time-factor", "inf"], ["--time-factor"]),
        ("--sbatch-arg that is not an option", ["--executor", "slurm", "--sbatch-arg=job.sh"], ["job.sh"]),
        ("--sbatch-arg=--array", ["--executor", "slurm", "--sbatch-arg=--array=0-9"], ["--array"]),
        ("--sbatch-arg=--dependency", ["--executor", "slurm", "--sbatch-arg=--dependency=afterok:1"],
         ["--dependency"]),
        ("--sbatch-arg=-d attached", ["--executor", "slurm", "--sbatch-arg=-dafterok:1"], ["-d"]),
        ("executor.sbatch_args with --wrap", ["--executor", "slurm", "--set", "executor.sbatch_args=--wrap=ls"],
         ["executor.sbatch_args"]),
        ("--qsub-arg=-hold_jid", ["--executor", "gridengine", "--qsub-arg=-hold_jid", "--qsub-arg=7"], ["-hold_jid"]),
        ("--max-minutes below a train that cannot resume",
         ["--executor", "slurm", "--max-minutes", "10", "--set", "sweep.base.train.steps=100000000", "--set",
          "sweep.base.train.checkpoint_every=0"], ["cannot resume"]),
        ("executor.command_timeout 0", ["--executor", "slurm", "--set", "executor.command_timeout=0"],
         ["executor.command_timeout"])]:
    case("batch flags", description, ["run", smoke, "--out", path("batch"), "--dry-run"] + flags, names)
case("batch flags", "grain job STUDY report HASH", ["job", study_folder, "report", "0123456789abcdef"], ["no hash"])

# --- grain compare: tolerances, records, --out -----------------------------------------------------
def tolerance(name, text):
    open(path(name), "w").write(text)
    return path(name)


compare_out = lambda: path("cmp%d" % len(cases))  # noqa: E731
for description, text, names in [
        ("a tolerance key given twice", "default: 0.5\ndefault: 0.0\n", ["given twice"]),
        ("a second YAML document", "default: 0.0\n---\ndefault: 0.5\n", ["2 YAML documents"]),
        ("a key that covers no metric (a typo)", "evaluate/bsae: 0.0\n", ["evaluate/bsae"]),
        ("a tolerance of .nan", "default: .nan\n", ["default"]),
        ("a tolerance of -1", "default: -1\n", ["default"])]:
    name = "tol%d.yaml" % len(cases)
    case("compare", description,
         ["compare", study_folder, study_folder, "--tolerance", tolerance(name, text), "--out", compare_out()], [name])
os.mkdir(path("tol_folder.yaml"))
case("compare", "a tolerance that is a folder",
     ["compare", study_folder, study_folder, "--tolerance", path("tol_folder.yaml"), "--out", compare_out()],
     ["tol_folder.yaml"])
os.symlink(path("loop_b.yaml"), path("loop_a.yaml"))
os.symlink(path("loop_a.yaml"), path("loop_b.yaml"))
case("compare", "a tolerance that is a symlink loop",
     ["compare", study_folder, study_folder, "--tolerance", path("loop_a.yaml"), "--out", compare_out()],
     ["loop_a.yaml"])
case("compare", "--out a file", ["compare", study_folder, study_folder, "--out", path("a_file")], ["a_file"])
case("compare", "--out read-only", ["compare", study_folder, study_folder, "--out", "/proc/grain_compare"],
     ["/proc/grain_compare"])
os.mkdir(path("full_folder"))
open(path("full_folder/results.csv"), "w").write("x\n")
case("compare", "--out a folder of other files", ["compare", study_folder, study_folder, "--out",
                                                  path("full_folder")], ["full_folder"])


def moved_study(name, change):
    """A copy of the study's out folder (store linked) whose run.json `change` edits."""
    out = path("moved_" + name)
    os.makedirs(os.path.join(out, "studies"))
    shutil.copytree(study_folder, os.path.join(out, "studies", "smoke"), symlinks=True)
    os.symlink(os.path.join(out_folder, "store"), os.path.join(out, "store"))
    run_path = os.path.join(out, "studies", "smoke", "run.json")
    value = json.load(open(run_path))
    change(value)
    json.dump(value, open(run_path, "w"))
    return os.path.join(out, "studies", "smoke")


def first_model(key, value):
    def change(run):
        run["sweep"]["models"][0][key] = value
    return change


for description, value in [("a record path of ../../etc", "../../etc"), ("a record path of /etc", "/etc")]:
    case("compare", description, ["compare", study_folder, moved_study(str(len(cases)), first_model("evaluate", value)),
                                  "--out", compare_out()], ["sweep.models.evaluate"])
case("compare", "a provenance of a newer store schema",
     ["compare", study_folder, moved_study("schema", lambda run: run["provenance"].__setitem__("schema_version", 99)),
      "--out", compare_out()], ["schema_version"])

# --- grain compare on benchmark results (issue 27) ------------------------------------------------
os.mkdir(path("bench"))  # of its own: the battery's folder stays one that is neither a study nor benchmarks


def bench_file(name, benchmarks, context=True):
    value = {"benchmarks": benchmarks}
    if context:
        value["context"] = {"host_name": "h", "executable": "grain_bench"}
    json.dump(value, open(path("bench/" + name), "w"))
    return path("bench/" + name)


def bench_run(name, real=1.0, unit="us", **extra):
    run = {"name": name, "run_name": name, "run_type": "iteration", "threads": 1, "iterations": 10,
           "real_time": real, "cpu_time": real, "time_unit": unit}
    run.update(extra)
    return run


good_bench = bench_file("bench_good.json", [bench_run("BM_x", 1.0 + 0.01 * k) for k in range(6)])
for description, benchmarks, argv_tail, names in [
        ("aggregates only", [dict(bench_run("BM_x"), run_type="aggregate", aggregate_name="median")], [],
         ["--benchmark_report_aggregates_only"]),
        ("no benchmark runs (a filter that matched none)", [], [], ["no benchmark runs"]),
        ("a time unit of hours", [bench_run("BM_x", unit="h")], [], ["time_unit"]),
        ("a real time of 0", [bench_run("BM_x", real=0.0)], [], ["real_time"]),
        ("a real time that is a string", [bench_run("BM_x", real="fast")], [], ["real_time"]),
        ("a run type of 'warmup'", [dict(bench_run("BM_x"), run_type="warmup")], [], ["run_type"]),
        ("one benchmark on 1 and 2 threads", [bench_run("BM_x"), dict(bench_run("BM_x"), threads=2)], [],
         ["threads"])]:
    name = "bench%d.json" % len(cases)
    case("benchmark compare", description,
         ["compare", good_bench, bench_file(name, benchmarks), "--out", compare_out()] + argv_tail, [name])
open(path("bench/bench_not.json"), "w").write("{\"benchmarks\": [")
case("benchmark compare", "a file that is not JSON",
     ["compare", good_bench, path("bench/bench_not.json"), "--out", compare_out()], ["bench_not.json"])
for description, flags, names in [
        ("--perf-alpha 0", ["--perf-alpha", "0"], ["--perf-alpha"]),
        ("--perf-alpha 1.5", ["--perf-alpha", "1.5"], ["--perf-alpha"]),
        ("--perf-alpha nan", ["--perf-alpha", "nan"], ["--perf-alpha"]),
        ("--perf-min-effect -0.1", ["--perf-min-effect", "-0.1"], ["--perf-min-effect"]),
        ("--perf-min-effect inf", ["--perf-min-effect", "inf"], ["--perf-min-effect"]),
        ("--perf-time gpu", ["--perf-time", "gpu"], ["--perf-time"]),
        ("--timings maybe", ["--timings", "maybe"], ["--timings"]),
        ("--tolerance with benchmarks", ["--tolerance", tolerance("tol_bench.yaml", "default: 0.1\n")],
         ["--tolerance"])]:
    case("benchmark compare", description, ["compare", good_bench, good_bench, "--out", compare_out()] + flags,
         names)
case("benchmark compare", "a study against benchmark results",
     ["compare", study_folder, good_bench, "--out", compare_out()], [study_folder])


def identical_no_change(code, err):
    return None if code == 0 else "identical benchmark results must compare with exit 0"


case("benchmark compare", "the same results on both sides (no change, exit 0)",
     ["compare", good_bench, good_bench, "--out", compare_out()], [], check=identical_no_change)

# --- messages that must name the key at fault -------------------------------------------------------
for description, sets, names in [
        ("cup spacing 1e-7", ["scene.cup.particle_spacing=1.0e-7"], ["scene.cup.particle_spacing"]),
        ("frame_rate 1e-300", ["simulator.frame_rate=1.0e-300"], ["simulator.frame_rate"]),
        ("particles_per_cell 10^9", ["simulator.particles_per_cell=1000000000"], ["simulator.particles_per_cell"]),
        ("fill_height 10^4 m", ["simulator.fill_height=10000"], ["simulator.fill_height"])]:
    argv = ["run", smoke, "--out", path("named"), "--dry-run"]
    for s_ in sets:
        argv += ["--set", s_]
    case("messages", description, argv, names)
huge = npy_raw("big.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (400000000000, 3), }")
case("messages", "GRAIN_MEMORY_LIMIT_MB=1e20 and a huge .npy", ["metric", "sinkhorn", huge, good], ["big.npy"],
     env={"GRAIN_MEMORY_LIMIT_MB": "1e20"})
case("messages", "--out ''", ["run", smoke, "--out", ""], ["--out"])

# --- environment and names ---------------------------------------------------------------------------
case("environment", "GRAIN_DISABLE_BF16=yes", ["run", smoke, "--out", path("bf16"), "--dry-run", "--set",
                                                "sweep.base.model.precision=bf16"], ["GRAIN_DISABLE_BF16"],
     env={"GRAIN_DISABLE_BF16": "yes"})
case("environment", "GRAIN_MEMORY_LIMIT_MB=abc", ["metric", "sinkhorn", good, good], ["GRAIN_MEMORY_LIMIT_MB"],
     env={"GRAIN_MEMORY_LIMIT_MB": "abc"})
cpu_flags = open("/proc/cpuinfo").read().split()


def bf16_notice(code, err):
    if code != 0:
        return "the train failed (exit %d)" % code
    if "GRAIN_DISABLE_BF16 is set" in err:
        return "GRAIN_DISABLE_BF16=0 disabled bf16"
    if "avx512_bf16" in cpu_flags:
        kernel = "amx" if "amx_bf16" in cpu_flags else "avx512_bf16"
        if "bf16 products on the %s kernel" % kernel not in err:
            return "bf16 did not run on the %s kernel this CPU has" % kernel
    elif "neither AVX512-BF16 nor AMX-BF16" not in err:
        return "the notice does not say what the CPU lacks"
    return None


bf16_point = path("bf16_point.yaml")
open(bf16_point, "w").write("model: {K: 1, C: 2, latent: 8, hidden: 8, precision: bf16}\n"
                            "train: {steps: 4, steps_per_epoch: 2, validate_every: 100}\n")
case("environment", "GRAIN_DISABLE_BF16=0 leaves bf16 to the CPU: its kernel, or what it lacks, is said",
     ["train", dataset, "--config", bf16_point, "--out", path("bf16_train")], [], check=bf16_notice,
     env={"GRAIN_DISABLE_BF16": "0"})
for length in (200, 256, 300):
    case("environment", "a study name of %d characters" % length,
         ["run", smoke, "--out", path("names"), "--dry-run", "--set", "name=" + "n" * length], ["name is"])


# --- issue 37: the store verifies what it serves --------------------------------------------------
# Each case damages one output of a copy of the study's store; the run must name it, set it aside
# and redo the job (exit 0), never serve it.
submitted = json.load(open(os.path.join(study_folder, "submitted.json")))
study_sets = []
for s_ in submitted.get("sets", []):
    study_sets += ["--set", s_]


def store_copy(name):
    copy = path(name)
    shutil.copytree(out_folder, copy, symlinks=True)
    return copy


def first_job(copy, stage):
    folder = os.path.join(copy, "store", stage)
    return os.path.join(folder, sorted(n for n in os.listdir(folder) if not n.startswith("."))[0])


def damaged_redone(copy, stage):
    def check(code, err):
        if code != 0:
            return "the rerun failed (exit %d)" % code
        if "damaged in the store" not in err:
            return "the damaged job was not named"
        if not any(n.startswith(".damaged-") for n in os.listdir(os.path.join(copy, "store", stage))):
            return "the damaged folder was not set aside"
        return None
    return check


def truncate(name):
    size = os.path.getsize(name)
    with open(name, "r+b") as f:
        f.truncate(size // 2)


def flip_in_place(name):
    data = bytearray(open(name, "rb").read())
    data[len(data) // 2] ^= 0x10
    open(name, "wb").write(bytes(data))


for description, stage, damage in [
        ("a train job's model.safetensors deleted", "train", lambda job: os.remove(os.path.join(job, "model.safetensors"))),
        ("the dataset's train.h5 cut in half", "dataset", lambda job: truncate(os.path.join(job, "train.h5"))),
        ("a simulation's trajectory.h5 with one bit flipped", "simulate",
         lambda job: flip_in_place(os.path.join(job, "trajectory.h5"))),
        ("an evaluation's summary.json deleted", "evaluate", lambda job: os.remove(os.path.join(job, "summary.json")))]:
    copy = store_copy("store%d" % len(cases))
    damage(first_job(copy, stage))
    case("store", description, ["--threads", "1", "run", smoke, "--out", copy] + study_sets, [],
         check=damaged_redone(copy, stage))
copy = store_copy("store_swap")
models = sorted(n for n in os.listdir(os.path.join(copy, "store", "train")) if not n.startswith("."))
shutil.copy(os.path.join(copy, "store", "train", models[1], "model.safetensors"),
            os.path.join(copy, "store", "train", models[0], "model.safetensors"))
case("store", "one train job's model copied over another's", ["--threads", "1", "run", smoke, "--out", copy] +
     study_sets, [], check=damaged_redone(copy, "train"))
pruned = store_copy("store_pruned")
subprocess.run([grain, "prune", pruned], capture_output=True)


def all_stored(code, err):
    return None if code == 0 else "the dry run of a pruned store failed (exit %d)" % code


case("store", "a pruned store: its dry run", ["run", smoke, "--out", pruned, "--dry-run"] + study_sets, [],
     check=all_stored)
case("store", "a pruned store: its report", ["report", os.path.join(pruned, "studies", "smoke")], [],
     check=lambda code, err: None if code == 0 else "the report of a pruned store failed")
stripped = store_copy("store_stripped")
evaluated = os.path.join(first_job(stripped, "evaluate"), "summary.json")
summary = json.load(open(evaluated))
for split in summary.get("splits", {}).values():
    split.pop("mean_sinkhorn", None)
json.dump(summary, open(evaluated, "w"), indent=1)
case("store", "compare with a summary stripped of a metric", ["compare", os.path.join(stripped, "studies", "smoke"),
                                                                os.path.join(stripped, "studies", "smoke"), "--out",
                                                                path("cmp_stripped")], ["summary.json: damaged"])

# --- issue 37: readers that ignore what they do not know ---------------------------------------------
model_config = json.loads(meta["grain.model"])
for description, changed_meta, changed_tensors, names in [
        ("an unknown grain.model key (valid digest)", dict(meta, **{"grain.model": json.dumps(dict(model_config,
                                                                                                 heads=4))}),
         tensors, ["unknown key 'heads'"]),
        ("an extra tensor (valid digest)", meta, dict(tensors, **{"extra.weight": next(iter(tensors.values()))}),
         ["'extra.weight' is not one of the model's"]),
        ("a NaN weight (valid digest)", meta,
         dict(tensors, **{k: (v[0], struct.pack("<f", float("nan")) + v[1][4:]) for k, v in list(tensors.items())[:1]}),
         ["holds nan"])]:
    case("strict readers", description,
         ["rollout", write_safetensors(path("strict%d.safetensors" % len(cases)), changed_meta, changed_tensors),
          dataset, "--out", path("s%d.h5" % len(cases))], names)
raw_ckpt = open(checkpoint, "rb").read()
hdr_text = raw_ckpt[8:8 + header_length].decode()
first_tensor = sorted(k for k in json.loads(hdr_text) if k != "__metadata__")[0]
entry_at = hdr_text.find('"%s"' % first_tensor)
entry = hdr_text[entry_at:hdr_text.find("}", entry_at) + 1]
twice_text = "{" + entry + "," + hdr_text[1:]
twice_text += " " * ((8 - len(twice_text) % 8) % 8)
open(path("twice.safetensors"), "wb").write(struct.pack("<Q", len(twice_text)) + twice_text.encode() +
                                            raw_ckpt[8 + header_length:])
case("strict readers", "a tensor named twice in the header", ["rollout", path("twice.safetensors"), dataset, "--out",
                                                               path("s_twice.h5")], ["twice"])
# A file from before digests with a mantissa bit flipped: read (the policy), and the note says
# what a file without a digest cannot prove.
v1 = dict(hdr=json.loads(hdr_text))
v1["hdr"]["__metadata__"].pop("grain.digest", None)
v1["hdr"]["__metadata__"]["grain.format"] = "gns-checkpoint-1"
v1_text = json.dumps(v1["hdr"], separators=(",", ":"))
v1_text += " " * ((8 - len(v1_text) % 8) % 8)
v1_data = bytearray(raw_ckpt[8 + header_length:])
v1_data[0] ^= 0x01  # the lowest mantissa bit of the first weight
open(path("v1.safetensors"), "wb").write(struct.pack("<Q", len(v1_text)) + v1_text.encode() + bytes(v1_data))
case("strict readers", "a version-1 checkpoint (no digest) with a mantissa bit flipped: read with the policy's note",
     ["rollout", path("v1.safetensors"), dataset, "--out", path("s_v1.h5")], [],
     check=lambda code, err: None if code in (0, 1) and "from before digests" in err else "no note of the policy")
if os.path.exists(state_file) or os.path.exists(path("state.safetensors")):
    smeta, stensors = read_safetensors(path("state.safetensors"))
    fields = json.loads(smeta["grain.state"])
    for description, changed_meta, changed_tensors, names in [
            ("a training state with an unknown grain.state key (valid digest)",
             dict(smeta, **{"grain.state": json.dumps(dict(fields, momentum=0.9))}), stensors, ["unknown key 'momentum'"]),
            ("a training state with a NaN Adam moment (valid digest)", smeta,
             dict(stensors, **{k: (v[0], struct.pack("<f", float("nan")) + v[1][4:])
                               for k, v in stensors.items() if k.startswith("adam_second.")}), ["holds nan"])]:
        case("strict readers", description,
             ["train", dataset, "--config", point, "--resume",
              write_safetensors(path("sstate%d.safetensors" % len(cases)), changed_meta, changed_tensors), "--out",
              path("t%d" % len(cases))], names)

# --- issue 37: benchmark results, executor arithmetic, limits, flags that contradict ----------------
for description, benchmarks, names in [
        ("one name in two families", [dict(bench_run("BM_x"), family_index=0), dict(bench_run("BM_x"), family_index=1)],
         ["two benchmarks"]),
        ("iterations 0", [bench_run("BM_x", iterations=0)], ["iterations"]),
        ("no time_unit", [{k: v for k, v in bench_run("BM_x").items() if k != "time_unit"}], ["time_unit"]),
        ("an empty name", [bench_run("")], ["not empty"]),
        ("the base on 1 thread, the new on 2", [dict(bench_run("BM_x"), threads=2)], ["threads"])]:
    name = "bench%d.json" % len(cases)
    case("benchmark compare", description,
         ["compare", good_bench, bench_file(name, benchmarks), "--out", compare_out()], [name])
case("benchmark compare", "--timings with benchmark results",
     ["compare", good_bench, good_bench, "--out", compare_out(), "--timings", "information"], ["--timings"])
for description, flags, names in [
        ("--time-factor 1e308 (negative core-hours)", ["--executor", "slurm", "--time-factor", "1e308"],
         ["time_factor"]),
        ("executor.memory_factor 1e300 (overflowed to 512 MB)",
         ["--executor", "slurm", "--set", "executor.memory_factor=1e300"], ["memory_factor"]),
        ("--qsub-arg -l h_rt (grain's own resource)", ["--executor", "gridengine", "--qsub-arg=-l",
                                                       "--qsub-arg=h_rt=100"], ["h_rt"]),
        ("--sbatch-arg=--arr (sbatch expands it to --array)", ["--executor", "slurm", "--sbatch-arg=--arr=0-3"],
         ["--array"])]:
    case("batch flags", description, ["run", smoke, "--out", path("batch"), "--dry-run"] + flags, names)
loud_bin = path("loud_bin")
os.mkdir(loud_bin)
for command_name in ("sbatch", "qsub"):
    open(os.path.join(loud_bin, command_name), "w").write("#!/bin/sh\nyes 'the scheduler says no' | head -c 200000000\n"
                                                          "exit 1\n")
    os.chmod(os.path.join(loud_bin, command_name), 0o755)
case("scheduler commands", "sbatch fails printing 200 MB (quoted by its ends)",
     ["run", smoke, "--out", path("loud"), "--executor", "slurm"] + tiny, ["sbatch"],
     env={"PATH": loud_bin + ":" + os.environ["PATH"]})
for command, names in [("train", ["GRAIN_MEMORY_LIMIT_MB"]), ("evaluate", ["GRAIN_MEMORY_LIMIT_MB"])]:
    argv = (["train", dataset, "--config", point, "--out", path("mem_train")] if command == "train" else
            ["evaluate", checkpoint, dataset, "--out", path("mem_eval")])
    case("limits", "GRAIN_MEMORY_LIMIT_MB=0.1 and grain " + command, argv, names,
         env={"GRAIN_MEMORY_LIMIT_MB": "0.1"})
other_cup = path("other_cup.yaml")
open(other_cup, "w").write(subprocess.run([grain, "config", "study", "--config", smoke, "--set", "scene.cup.height=0.12"],
                                          capture_output=True, text=True).stdout)
case("flags", "evaluate --study with another cup than the checkpoint's",
     ["evaluate", checkpoint, dataset, "--study", other_cup, "--out", path("f_cup")], ["scene.cup.height"])
case("flags", "plan through a checkpoint of another cup",
     ["plan", dataset, "--study", smoke, "--checkpoint", checkpoint, "--set", "scene.cup.height=0.12", "--out",
      path("f_plan")], ["scene.cup.height"])
case("flags", "grain train --point with --config (the config was ignored)",
     ["train", dataset, "--study", smoke, "--point", "base", "--config", point, "--out", path("f_point")],
     ["--point base and --config"])
os.mkfifo(path("fifo.npy"))
for description, argv, names in [
        ("a FIFO as an .npy file", ["metric", "sinkhorn", path("fifo.npy"), good], ["is a FIFO"]),
        ("/dev/zero as an .npy file", ["metric", "sinkhorn", "/dev/zero", good], ["character device"]),
        ("a folder as the checkpoint", ["rollout", work, dataset, "--out", path("d.h5")], ["is a folder"]),
        ("a FIFO as the study", ["run", path("fifo.npy"), "--dry-run"], ["is a FIFO"])]:
    case("messages", description, argv, names)


# --- run them --------------------------------------------------------------------------------
def limited(file_limit):
    if file_limit is None:
        return None

    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_limit, file_limit))
    return apply


base_env = dict(os.environ, OMP_NUM_THREADS="1")
results = {}
problems = []
for reader, description, argv, names, check, extra_env, file_limit in cases:
    env = dict(base_env, **extra_env)
    for key in [k for k, v in extra_env.items() if v is None]:
        env.pop(key, None)
    command = argv if isinstance(argv, str) else [grain] + argv
    try:
        done = subprocess.run(command, capture_output=True, text=True, errors="replace", timeout=60, env=env,
                              cwd=work, shell=isinstance(argv, str), preexec_fn=limited(file_limit))
        code, err = done.returncode, done.stderr.strip()
        if code < 0:
            verdict = "crash"
        elif code == 3 or "internal error" in err:
            verdict = "internal error"
        elif check is not None:
            wrong = check(code, err)
            verdict = "correct result" if wrong is None else ("accepted" if code == 0 else "unclear error")
            if wrong is not None:
                err = wrong + " | " + err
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
    if verdict not in ("named error", "correct result"):
        problems.append((reader, description, verdict, code, err.splitlines()[-1] if err else ""))

kinds = ["named error", "correct result", "unclear error", "accepted", "internal error", "crash", "hang"]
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
