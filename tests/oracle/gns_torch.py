"""The GNS network of models/gns in PyTorch, written the way a researcher would: concatenated
messages [edge, receiver, sender] through nn.Linear, index_add_ at the receiver. Used by the
oracle test (gns_torch_oracle.py) and the timing peer (bench/peers/gns_torch.py).

Loads grain's safetensors checkpoints with json + numpy (Debian has no safetensors
package): an 8-byte little-endian header length, a JSON header, then F32 data."""
import json
import struct

import numpy as np
import torch
from torch import nn


def read_safetensors(path):
    with open(path, "rb") as f:
        length = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(length))
        data = f.read()
    metadata = header.pop("__metadata__", {})
    tensors = {}
    for name, info in header.items():
        assert info["dtype"] == "F32", name
        begin, end = info["data_offsets"]
        tensors[name] = np.frombuffer(data[begin:end], dtype="<f4").reshape(info["shape"]).copy()
    return tensors, metadata


def mlp(sizes, layer_norm):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    if layer_norm:
        layers.append(nn.LayerNorm(sizes[-1]))
    return nn.Sequential(*layers)


class Gns(nn.Module):
    def __init__(self, node_in, edge_in, latent, hidden, hidden_layers, K, out=3):
        super().__init__()
        h = [hidden] * hidden_layers
        self.node_encoder = mlp([node_in, *h, latent], True)
        self.edge_encoder = mlp([edge_in, *h, latent], True)
        self.edge_update = nn.ModuleList([mlp([3 * latent, *h, latent], True) for _ in range(K)])
        self.node_update = nn.ModuleList([mlp([2 * latent, *h, latent], True) for _ in range(K)])
        self.decoder = mlp([latent, *h, out], False)

    def forward(self, nodes, edges, senders, receivers):
        v = self.node_encoder(nodes)
        e = self.edge_encoder(edges)
        for edge_mlp, node_mlp in zip(self.edge_update, self.node_update):
            delta = edge_mlp(torch.cat([e, v[receivers], v[senders]], dim=1))
            aggregate = torch.zeros_like(v).index_add_(0, receivers, delta)
            v = v + node_mlp(torch.cat([v, aggregate], dim=1))
            e = e + delta
        return self.decoder(v)

    # grain's tensor names (models/gns/checkpoint.h) for each parameter of this module.
    def grain_names(self):
        names = {}
        blocks = [("node_encoder", self.node_encoder), ("edge_encoder", self.edge_encoder), ("decoder", self.decoder)]
        for k in range(len(self.edge_update)):
            blocks.append((f"processor.{k}.edge", self.edge_update[k]))
            blocks.append((f"processor.{k}.node", self.node_update[k]))
        for prefix, sequential in blocks:
            linear = 0
            for module in sequential:
                if isinstance(module, nn.Linear):
                    names[f"{prefix}.linear{linear}.weight"] = module.weight
                    names[f"{prefix}.linear{linear}.bias"] = module.bias
                    linear += 1
                elif isinstance(module, nn.LayerNorm):
                    names[f"{prefix}.norm.weight"] = module.weight
                    names[f"{prefix}.norm.bias"] = module.bias
        return names

    def load_grain(self, tensors):
        with torch.no_grad():
            for name, parameter in self.grain_names().items():
                value = torch.from_numpy(tensors[name])
                assert value.shape == parameter.shape, (name, value.shape, parameter.shape)
                parameter.copy_(value)


def from_checkpoint(path):
    """The network of a grain checkpoint, its metadata and tensors."""
    tensors, metadata = read_safetensors(path)
    shape = json.loads(metadata["grain.network"])
    model = Gns(shape["node_in"], shape["edge_in"], shape["latent"], shape["hidden"], shape["hidden_layers"],
                shape["K"], shape["out"])
    model.load_grain(tensors)
    return model, metadata, tensors
