#pragma once
// safetensors checkpoints (docs/architecture.md, "The store and the records"): an 8-byte little-endian header length, a
// JSON header naming each tensor's dtype, shape and byte range, then the raw data; string
// metadata under "__metadata__". Loadable from PyTorch (safetensors.torch.load_file, or
// json + numpy).
//
// grain's own files carry an integrity digest in the metadata, "grain.digest": FNV-1a
// (64-bit) over every metadata key and value but the digest's own, then every tensor's name,
// shape and data bytes, in name order (DigestOf). FNV-1a's steps are bijections of its state,
// so any change of one byte, a bit flip included, changes it: it guards against damage, not
// against forgery.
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
  // On reading: the file's grain.digest, verified ("" when the file has none; the key is not
  // in `metadata`). Ignored on writing, which computes it.
  std::string digest;
};

// "fnv1a64:<16 hex digits>" of the checkpoint's metadata and tensors (as above).
std::string DigestOf(const Checkpoint& checkpoint);

// Writes atomically (temporary file renamed), with its grain.digest. Throws UserError when
// it cannot be written.
void WriteSafetensors(const std::string& path, const Checkpoint& checkpoint);
// Throws UserError naming the file and the problem for a missing or malformed file, a
// tensor that is not F32, or contents that do not match the file's grain.digest.
Checkpoint ReadSafetensors(const std::string& path);

}  // namespace grain
