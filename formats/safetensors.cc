#include "formats/safetensors.h"

#include <cstdint>
#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"

namespace grain {

void WriteSafetensors(const std::string& path, const Checkpoint& checkpoint) {
  nlohmann::ordered_json header;
  if (!checkpoint.metadata.empty()) header["__metadata__"] = checkpoint.metadata;
  size_t offset = 0;
  for (const auto& [name, tensor] : checkpoint.tensors) {
    long long count = 1;
    for (long long extent : tensor.shape) count *= extent;
    GRAIN_CHECK(count == static_cast<long long>(tensor.data.size()));
    header[name] = {
        {"dtype", "F32"}, {"shape", tensor.shape}, {"data_offsets", {offset, offset + 4 * tensor.data.size()}}};
    offset += 4 * tensor.data.size();
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // the data starts 8-byte aligned
  const std::string temporary = TemporaryPath(path);
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    const uint64_t length = text.size();
    unsigned char bytes[8];
    for (int i = 0; i < 8; ++i) bytes[i] = static_cast<unsigned char>(length >> (8 * i));
    out.write(reinterpret_cast<const char*>(bytes), 8);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    for (const auto& [name, tensor] : checkpoint.tensors) {
      out.write(reinterpret_cast<const char*>(tensor.data.data()),
                static_cast<std::streamsize>(4 * tensor.data.size()));
    }
    out.close();
    if (!out) {
      std::remove(temporary.c_str());
      throw UserError(path + ": cannot write the checkpoint");
    }
  }
  CommitFile(temporary, path);
}

Checkpoint ReadSafetensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UserError(path + ": no such checkpoint");
  in.seekg(0, std::ios::end);
  const auto file_size = static_cast<uint64_t>(in.tellg());
  in.seekg(0);
  unsigned char bytes[8] = {};
  in.read(reinterpret_cast<char*>(bytes), 8);
  uint64_t length = 0;
  for (int i = 0; i < 8; ++i) length |= static_cast<uint64_t>(bytes[i]) << (8 * i);
  if (!in || length > file_size - 8) throw UserError(path + ": not a safetensors file (bad header length)");
  std::string text(length, '\0');
  in.read(text.data(), static_cast<std::streamsize>(length));
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not a safetensors file (header is not JSON: " + e.what() + ")");
  }
  const uint64_t data_start = 8 + length;
  Checkpoint checkpoint;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") {
      for (const auto& [key, value] : entry.items()) checkpoint.metadata[key] = value.get<std::string>();
      continue;
    }
    if (entry.value("dtype", "") != "F32") {
      throw UserError(path + ": tensor '" + name + "' has dtype " + entry.value("dtype", "?") + "; grain reads F32");
    }
    Tensor tensor;
    tensor.shape = entry.at("shape").get<std::vector<long long>>();
    const auto offsets = entry.at("data_offsets").get<std::vector<uint64_t>>();
    long long count = 1;
    for (long long extent : tensor.shape) count *= extent;
    // Every comparison in the file's range, so that no sum wraps past 2^64 (an offset of
    // 2^64 - 64 would otherwise pass).
    if (offsets.size() != 2 || count < 0 || offsets[0] > offsets[1] || offsets[1] > file_size - data_start ||
        offsets[1] - offsets[0] != 4 * static_cast<uint64_t>(count)) {
      throw UserError(path + ": tensor '" + name + "' has a byte range that does not fit its shape or the file");
    }
    tensor.data.resize(static_cast<size_t>(count));
    in.seekg(static_cast<std::streamoff>(data_start + offsets[0]));
    in.read(reinterpret_cast<char*>(tensor.data.data()), static_cast<std::streamsize>(4 * count));
    checkpoint.tensors[name] = std::move(tensor);
  }
  return checkpoint;
}

}  // namespace grain
