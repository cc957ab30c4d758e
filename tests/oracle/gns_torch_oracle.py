"""The PyTorch oracle of grain's GNS (issue 4): builds the same network in PyTorch
(gns_torch.py), loads the grain checkpoint written by write_gns_case, and checks grain's
predicted accelerations and its gradient of the masked L1 loss, tensor by tensor, to a
relative 1e-4 (norm of the difference over the norm of PyTorch's value).

  write_gns_case DIR && /usr/bin/python3 tests/oracle/gns_torch_oracle.py DIR"""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gns_torch import from_checkpoint, read_safetensors  # noqa: E402

TOLERANCE = 1e-4


def relative(a, b):
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-30))


def main(folder):
    torch.set_num_threads(1)
    model, _, _ = from_checkpoint(os.path.join(folder, "model.safetensors"))
    load = lambda name: np.load(os.path.join(folder, name))  # noqa: E731
    nodes = torch.from_numpy(load("nodes.npy").astype(np.float32))
    edges = torch.from_numpy(load("edges.npy").astype(np.float32))
    index = torch.from_numpy(load("senders_receivers.npy").astype(np.int64))
    mask = torch.from_numpy(load("mask.npy")[:, 0] > 0.5)
    target = torch.from_numpy(load("target.npy").astype(np.float32))
    prediction = model(nodes, edges, index[:, 0].contiguous(), index[:, 1].contiguous())
    loss = torch.nn.functional.l1_loss(prediction[mask], target[mask])
    loss.backward()

    failures = []
    error = relative(load("prediction.npy"), prediction.detach().numpy())
    print(f"accelerations: relative error {error:.2e}")
    if not error < TOLERANCE:
        failures.append(f"accelerations differ by {error:.2e}")
    gradient, metadata = read_safetensors(os.path.join(folder, "gradient.safetensors"))
    loss_error = abs(float(metadata["loss"]) - loss.item()) / abs(loss.item())
    print(f"loss: grain {float(metadata['loss']):.6g}, torch {loss.item():.6g}")
    if not loss_error < TOLERANCE:
        failures.append(f"loss differs by {loss_error:.2e}")
    worst = 0.0
    names = model.grain_names()
    for name, parameter in names.items():
        error = relative(gradient[name], parameter.grad.numpy())
        worst = max(worst, error)
        if not error < TOLERANCE:
            failures.append(f"gradient of {name} differs by {error:.2e}")
    if len(gradient) != len(names):
        failures.append(f"grain wrote {len(gradient)} gradient tensors, the network has {len(names)}")
    print(f"gradients: {len(names)} tensors, worst relative error {worst:.2e}")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
