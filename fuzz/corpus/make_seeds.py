"""Writes the fuzz targets' seed inputs (run with Debian's /usr/bin/python3 from the repo root).

Small valid files of each kind, written the way other tools write them (numpy, h5py), so that
the fuzzer starts from inputs that pass the readers' first checks. The other seeds are copies of
grain's own files: the checkpoint is a smoke study's K=1 model, the metadata the smoke dataset's,
the studies are configs/*.yaml and a tiny one.
"""
import os
import numpy as np
import h5py

here = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(1)

np.save(os.path.join(here, "npy", "cloud_f8.npy"), rng.random((5, 3)))
np.save(os.path.join(here, "npy", "cloud_f4.npy"), rng.random((4, 3)).astype("<f4"))
np.save(os.path.join(here, "npy", "weights.npy"), rng.random(3))
with open(os.path.join(here, "npy", "version2.npy"), "wb") as f:
    np.lib.format.write_array(f, rng.random((2, 3)), version=(2, 0))

for name, with_pose in (("with_pose.h5", True), ("lagrangebench.h5", False)):
    with h5py.File(os.path.join(here, "split", name), "w") as f:
        for index in range(2):
            g = f.create_group("%05d" % index)
            g["position"] = rng.random((3, 4, 3)).astype("float32")
            g["particle_type"] = np.array([0, 0, 1, 1], dtype="int32")
            if with_pose:
                g["cup_pose"] = rng.random((3, 2)).astype("float32")
