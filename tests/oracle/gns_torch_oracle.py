"""The PyTorch oracle of grain's GNS (issue 4): builds the same network in PyTorch
(gns_torch.py), loads the grain checkpoint written by write_gns_case, and checks grain's
predicted accelerations and its gradient of the masked L1 loss, tensor by tensor, to a
relative 1e-4 (norm of the difference over the norm of PyTorch's value).

Where grain also wrote its bf16 case (bf16 products, float32 accumulation: issue 14), the
same forward and backward run under torch.autocast("cpu", dtype=torch.bfloat16): grain's bf16
accelerations and gradients must be as close to PyTorch's float32 as autocast's own are, to
within BF16_MEAN_FACTOR on the accelerations and on the mean over the gradient tensors, and
BF16_FACTOR on each tensor (two independent roundings of one small sum differ by chance by a
factor of 2; autocast also rounds every Linear's output to bf16, which grain keeps in float32).

  write_gns_case DIR && /usr/bin/python3 tests/oracle/gns_torch_oracle.py DIR"""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gns_torch import from_checkpoint, read_safetensors  # noqa: E402

TOLERANCE = 1e-4
BF16_MEAN_FACTOR = 1.25
BF16_FACTOR = 3.0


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
    if os.path.exists(os.path.join(folder, "prediction_bf16.npy")):
        failures += check_bf16(folder, nodes, edges, index, mask, target, prediction, names)
    else:
        print("bf16: grain wrote no bf16 case (no bf16 products on this CPU)")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


def check_bf16(folder, nodes, edges, index, mask, target, prediction32, names):
    failures = []
    fp32_grads = {name: p.grad.detach().clone().numpy() for name, p in names.items()}
    model16, _, _ = from_checkpoint(os.path.join(folder, "model.safetensors"))
    names16 = model16.grain_names()
    # LayerNorm in float32, as autocast does from PyTorch 2 on (1.13's CPU autocast passes it
    # the bf16 output of a Linear and fails).
    layer_norm = torch.nn.functional.layer_norm
    torch.nn.functional.layer_norm = lambda x, *args, **kwargs: layer_norm(x.float(), *args, **kwargs)
    try:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            prediction = model16(nodes, edges, index[:, 0].contiguous(), index[:, 1].contiguous())
    finally:
        torch.nn.functional.layer_norm = layer_norm
    prediction = prediction.float()
    loss = torch.nn.functional.l1_loss(prediction[mask], target[mask])
    loss.backward()
    reference = prediction32.detach().numpy()
    grain16 = np.load(os.path.join(folder, "prediction_bf16.npy"))
    autocast_error = relative(prediction.detach().numpy(), reference)
    grain_error = relative(grain16, reference)
    print(f"bf16 accelerations: grain {grain_error:.2e}, autocast {autocast_error:.2e} from float32; "
          f"grain from autocast {relative(grain16, prediction.detach().numpy()):.2e}")
    if not grain_error <= BF16_MEAN_FACTOR * autocast_error:
        failures.append(f"bf16 accelerations {grain_error:.2e} from float32, autocast's {autocast_error:.2e}")
    gradient, _ = read_safetensors(os.path.join(folder, "gradient_bf16.safetensors"))
    worst_ratio, worst_name, sums = 0.0, "", [0.0, 0.0]
    for name, parameter in names16.items():
        grain_error = relative(gradient[name], fp32_grads[name])
        autocast_error = relative(parameter.grad.float().numpy(), fp32_grads[name])
        sums[0] += grain_error
        sums[1] += autocast_error
        ratio = grain_error / max(autocast_error, 1e-12)
        if ratio > worst_ratio:
            worst_ratio, worst_name = ratio, name
        if not grain_error <= BF16_FACTOR * autocast_error:
            failures.append(f"bf16 gradient of {name}: {grain_error:.2e} from float32, autocast's {autocast_error:.2e}")
    count = len(names16)
    print(f"bf16 gradients: mean relative error from float32 grain {sums[0] / count:.2e}, autocast "
          f"{sums[1] / count:.2e}; worst ratio {worst_ratio:.2f} ({worst_name})")
    if not sums[0] <= BF16_MEAN_FACTOR * sums[1]:
        failures.append(f"bf16 gradients: mean error {sums[0] / count:.2e}, autocast's {sums[1] / count:.2e}")
    return failures


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
