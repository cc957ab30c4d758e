#pragma once
// safetensors checkpoints (docs/architecture.md, "The store and the records"): an 8-byte little-endian header length, a
// JSON header naming each tensor's dtype, shape and byte range, then the raw data; string
// metadata under "__metadata__". Loadable from PyTorch (safetensors.torch.load_file, or
// json + numpy).
#include <map>
#include <string>
#include <vector>

namespace grain {

struct Tensor {
  std::vector<long long> shape;
  std::vector<float> data;  // row-major, prod(shape) values; stored as little-endian F32
};

struct Checkpoint {
  std::map<std::string, Tensor> tensors;        // written in name order
  std::map<std::string, std::string> metadata;  // e.g. the model config as YAML or JSON
};

// Writes atomically (temporary file renamed). Throws UserError when it cannot be written.
void WriteSafetensors(const std::string& path, const Checkpoint& checkpoint);
// Throws UserError naming the file and the problem for a missing or malformed file, or a
// tensor that is not F32.
Checkpoint ReadSafetensors(const std::string& path);

}  // namespace grain
