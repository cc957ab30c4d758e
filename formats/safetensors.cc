#include "formats/safetensors.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"

namespace grain {
namespace {

constexpr const char* kDigestKey = "grain.digest";

// FNV-1a, 64-bit: xor then multiply by an odd prime, both bijections of the state.
class Fnv1a {
 public:
  void Add(const void* data, size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < size; ++i) {
      hash_ ^= bytes[i];
      hash_ *= 1099511628211ull;
    }
  }
  // A string and its length, so that no two sequences of strings run together alike.
  void Add(const std::string& text) {
    const uint64_t size = text.size();
    Add(&size, sizeof(size));
    Add(text.data(), text.size());
  }
  std::string Text() const {
    char text[32];
    std::snprintf(text, sizeof(text), "fnv1a64:%016llx", static_cast<unsigned long long>(hash_));
    return text;
  }

 private:
  uint64_t hash_ = 14695981039346656037ull;
};

}  // namespace

std::string DigestOf(const Checkpoint& checkpoint) {
  Fnv1a digest;
  for (const auto& [key, value] : checkpoint.metadata) {
    if (key == kDigestKey) continue;
    digest.Add(key);
    digest.Add(value);
  }
  for (const auto& [name, tensor] : checkpoint.tensors) {
    digest.Add(name);
    const uint64_t rank = tensor.shape.size();
    digest.Add(&rank, sizeof(rank));
    digest.Add(tensor.shape.data(), sizeof(long long) * tensor.shape.size());
    digest.Add(tensor.data.data(), sizeof(float) * tensor.data.size());
  }
  return digest.Text();
}

void WriteSafetensors(const std::string& path, const Checkpoint& checkpoint) {
  nlohmann::ordered_json header;
  std::map<std::string, std::string> metadata = checkpoint.metadata;
  metadata[kDigestKey] = DigestOf(checkpoint);
  header["__metadata__"] = metadata;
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
  WriteFileAtomically(path, [&](std::ostream& out) {
    const uint64_t length = text.size();
    unsigned char bytes[8];
    for (int i = 0; i < 8; ++i) bytes[i] = static_cast<unsigned char>(length >> (8 * i));
    out.write(reinterpret_cast<const char*>(bytes), 8);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    for (const auto& [name, tensor] : checkpoint.tensors) {
      out.write(reinterpret_cast<const char*>(tensor.data.data()),
                static_cast<std::streamsize>(4 * tensor.data.size()));
    }
  });
}

Checkpoint ReadSafetensors(const std::string& path) {
  RequireReadableFile(path, "a safetensors checkpoint");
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
  // The JSON library takes a NUL for the end of the text: a header is JSON padded with spaces.
  if (const size_t nul = text.find('\0'); nul != std::string::npos) {
    throw UserError(path + ": not a safetensors file (a NUL byte at header offset " + std::to_string(nul) + ")");
  }
  nlohmann::json header;
  // JSON keeps the last of a key given twice: a tensor or metadata key named twice would
  // be half read without a word. The parser's callback sees every key of every object.
  std::vector<std::set<std::string>> keys;  // of the objects being parsed, innermost last
  std::string twice;
  const auto each = [&keys, &twice](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    if (event == nlohmann::json::parse_event_t::object_start) keys.emplace_back();
    if (event == nlohmann::json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    if (event == nlohmann::json::parse_event_t::key && !keys.empty() && twice.empty() &&
        !keys.back().insert(parsed.get<std::string>()).second) {
      twice = parsed.get<std::string>();
    }
    return true;
  };
  try {
    header = nlohmann::json::parse(text, each);
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not a safetensors file (header is not JSON: " + e.what() + ")");
  }
  if (!twice.empty()) {
    throw UserError(path + ": not a safetensors file grain reads: the header names '" + twice + "' twice");
  }
  if (!header.is_object()) throw UserError(path + ": not a safetensors file (header is not a JSON object)");
  const uint64_t data_start = 8 + length;
  std::string data;
  bool data_read = false;
  Checkpoint checkpoint;
  for (const auto& [name, entry] : header.items()) {
    // Every entry's shape is checked before it is read: a header written by another tool
    // may hold anything (nlohmann's own messages would name neither the file nor the key).
    if (!entry.is_object()) throw UserError(path + ": header entry '" + name + "' is not a JSON object");
    if (name == "__metadata__") {
      for (const auto& [key, value] : entry.items()) {
        if (!value.is_string()) throw UserError(path + ": __metadata__ key '" + key + "' is not a string");
        checkpoint.metadata[key] = value.get<std::string>();
      }
      continue;
    }
    const auto dtype = entry.find("dtype");
    if (dtype == entry.end() || !dtype->is_string() || *dtype != "F32") {
      throw UserError(path + ": tensor '" + name + "' has dtype " + (dtype == entry.end() ? "(none)" : dtype->dump()) +
                      "; grain reads F32");
    }
    const auto shape = entry.find("shape");
    const auto range = entry.find("data_offsets");
    const auto is_unsigned_list = [](const nlohmann::json& list) {
      return list.is_array() && std::all_of(list.begin(), list.end(), [](const nlohmann::json& v) {
               return v.is_number_unsigned() || (v.is_number_integer() && v.get<long long>() >= 0);
             });
    };
    if (shape == entry.end() || !is_unsigned_list(*shape)) {
      throw UserError(path + ": tensor '" + name + "' has no 'shape' list of sizes 0 or more");
    }
    if (range == entry.end() || !is_unsigned_list(*range) || range->size() != 2) {
      throw UserError(path + ": tensor '" + name + "' has no 'data_offsets' pair of byte offsets");
    }
    Tensor tensor;
    const auto offsets = range->get<std::vector<uint64_t>>();
    // The element count, refused as soon as it passes the file's size (no product wraps).
    uint64_t count = 1;
    for (const auto& extent : *shape) {
      const auto value = extent.get<uint64_t>();
      if (value != 0 && count > file_size / value)
        count = file_size + 1;  // too big for the file either way
      else
        count *= value;
      tensor.shape.push_back(static_cast<long long>(std::min<uint64_t>(value, file_size + 1)));
    }
    // Every comparison in the file's range, so that no sum wraps past 2^64 (an offset of
    // 2^64 - 64 would otherwise pass).
    if (count > file_size || offsets[0] > offsets[1] || offsets[1] > file_size - data_start ||
        offsets[1] - offsets[0] != 4 * count) {
      throw UserError(path + ": tensor '" + name + "' has a byte range that does not fit its shape or the file");
    }
    if (!data_read) {
      // The data in one read (the file's own bytes: no size taken on trust).
      data.resize(static_cast<size_t>(file_size - data_start));
      in.seekg(static_cast<std::streamoff>(data_start));
      in.read(data.data(), static_cast<std::streamsize>(data.size()));
      if (!in) throw UserError(path + ": tensor '" + name + "' could not be read whole");
      data_read = true;
    }
    tensor.data.resize(static_cast<size_t>(count));
    if (count > 0) std::memcpy(tensor.data.data(), data.data() + offsets[0], static_cast<size_t>(4 * count));
    checkpoint.tensors[name] = std::move(tensor);
  }
  if (const auto stored = checkpoint.metadata.find(kDigestKey); stored != checkpoint.metadata.end()) {
    const std::string computed = DigestOf(checkpoint);
    if (stored->second != computed) {
      throw UserError(path + ": the file is damaged: its contents do not match the digest written with them (" +
                      kDigestKey + " " + stored->second + ", computed " + computed + ")");
    }
    checkpoint.digest = stored->second;
    checkpoint.metadata.erase(stored);
  }
  return checkpoint;
}

}  // namespace grain
