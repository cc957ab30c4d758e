"""Makes the two example sand distributions shipped in this folder (run with /usr/bin/python3).

Both hold 1360 grains (70 % of the paper's 1945 particles) inside the 0.1 x 0.2 m floor of
the container: `heap.npy` a conical heap near one end, `layer.npy` a flat layer 1 cm deep
over the far half. Seeded, so the files are reproducible.
"""
import numpy as np

rng = np.random.default_rng(20221)
n = 1360

# Conical heap: radius 4 cm, height 3 cm, centred at (0.05, 0.05).
r = 0.04 * np.sqrt(rng.uniform(size=n))
theta = rng.uniform(0, 2 * np.pi, size=n)
z = rng.uniform(size=n) * 0.03 * (1 - r / 0.04)
heap = np.stack([0.05 + r * np.cos(theta), 0.05 + r * np.sin(theta), z], axis=1)

# Layer over y in [0.1, 0.2], 1 cm deep.
layer = np.stack([rng.uniform(0, 0.1, n), rng.uniform(0.1, 0.2, n), rng.uniform(0, 0.01, n)], axis=1)

np.save("heap.npy", heap.astype("<f8"))
np.save("layer.npy", layer.astype("<f8"))
