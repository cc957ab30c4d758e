#include "formats/manifest.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>

#include <openssl/evp.h>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/json_reader.h"

namespace grain {

namespace fs = std::filesystem;
using record_json::json;
using record_json::Reader;

namespace {

constexpr int kManifestVersion = 1;

// An output of the job: not the manifest, not a log at the top of the folder (appended to
// after the job ends), not an atomic write's leftover.
bool IsOutput(const fs::path& relative) {
  const std::string name = relative.filename().string();
  if (name.find(".tmp.") != std::string::npos) return false;
  if (relative.has_parent_path()) return true;
  return name != kManifestFile && relative.extension() != ".log";
}

json EntriesJson(const std::vector<ManifestEntry>& entries) {
  json out = json::array();
  for (const ManifestEntry& e : entries) out.push_back({{"path", e.path}, {"bytes", e.bytes}, {"sha256", e.sha256}});
  return out;
}

std::vector<ManifestEntry> EntriesOf(const Reader& r) {
  std::vector<ManifestEntry> out;
  for (const Reader& item : r.Items()) {
    ManifestEntry e{item.At("path").String(), item.At("bytes").Unsigned(), item.At("sha256").String()};
    if (e.sha256.size() != 64 || e.sha256.find_first_not_of("0123456789abcdef") != std::string::npos) {
      item.At("sha256").Fail("64 lowercase hex digits (a SHA-256)");
    }
    const fs::path path(e.path);
    if (e.path.empty() || path.is_absolute() ||
        std::any_of(path.begin(), path.end(), [](const fs::path& part) { return part == ".."; })) {
      item.At("path").Fail("a path inside the job's folder");
    }
    out.push_back(std::move(e));
  }
  return out;
}

std::string WithThousands(uint64_t n) {
  std::string digits = std::to_string(n);
  for (int k = static_cast<int>(digits.size()) - 3; k > 0; k -= 3) digits.insert(static_cast<size_t>(k), ",");
  return digits;
}

}  // namespace

std::string FileSha256(const std::string& path) {
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) throw UserError(path + ": cannot read it to take its digest");
  std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> context(EVP_MD_CTX_new(), &EVP_MD_CTX_free);
  GRAIN_CHECK(context && EVP_DigestInit_ex(context.get(), EVP_sha256(), nullptr) == 1);
  std::vector<unsigned char> buffer(1 << 20);
  size_t read;
  while ((read = std::fread(buffer.data(), 1, buffer.size(), file.get())) > 0) {
    GRAIN_CHECK(EVP_DigestUpdate(context.get(), buffer.data(), read) == 1);
  }
  if (std::ferror(file.get())) throw UserError(path + ": cannot read it to take its digest");
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  GRAIN_CHECK(EVP_DigestFinal_ex(context.get(), digest, &size) == 1 && size == 32);
  std::string hex(64, '0');
  for (unsigned int k = 0; k < size; ++k) std::snprintf(&hex[2 * k], 3, "%02x", digest[k]);
  return hex;
}

Manifest ManifestOf(const std::string& folder) {
  Manifest manifest;
  for (const auto& entry : fs::recursive_directory_iterator(folder)) {
    if (!entry.is_regular_file()) continue;
    const fs::path relative = fs::relative(entry.path(), folder);
    if (!IsOutput(relative)) continue;
    manifest.files.push_back(
        {relative.generic_string(), static_cast<uint64_t>(entry.file_size()), FileSha256(entry.path().string())});
  }
  std::sort(manifest.files.begin(), manifest.files.end(),
            [](const ManifestEntry& a, const ManifestEntry& b) { return a.path < b.path; });
  return manifest;
}

void WriteManifest(const std::string& folder, const Manifest& manifest) {
  json root = {{"grain_manifest", kManifestVersion}, {"files", EntriesJson(manifest.files)}};
  if (manifest.pruned) root["left_out"] = EntriesJson(manifest.left_out);
  WriteFileAtomically((fs::path(folder) / kManifestFile).string(), root.dump(1) + "\n");
}

bool ReadManifest(const std::string& folder, Manifest* manifest) {
  const std::string path = (fs::path(folder) / kManifestFile).string();
  std::error_code error;
  if (!fs::exists(fs::symlink_status(path, error))) return false;
  const json root = record_json::ParseFile(path, "a stored job's manifest");
  const Reader r(root, path, "");
  if (r.At("grain_manifest").Int() != kManifestVersion) {
    r.At("grain_manifest").Fail("1 (the manifest version this grain reads)");
  }
  for (const std::string& key : r.Keys()) {
    if (key != "grain_manifest" && key != "files" && key != "left_out") {
      throw UserError(path + ": unknown key '" + key + "' (a manifest has grain_manifest, files and left_out)");
    }
  }
  *manifest = Manifest{};
  manifest->files = EntriesOf(r.At("files"));
  manifest->pruned = r.Has("left_out");
  if (manifest->pruned) manifest->left_out = EntriesOf(r.At("left_out"));
  return true;
}

std::string VerifyManifest(const std::string& folder, const Manifest& manifest) {
  for (const ManifestEntry& e : manifest.files) {
    const fs::path path = fs::path(folder) / e.path;
    std::error_code error;
    const fs::file_status status = fs::symlink_status(path, error);
    if (!fs::exists(status)) return e.path + ": missing (the manifest lists it)";
    if (!fs::is_regular_file(status)) return e.path + ": not a regular file";
    const uint64_t bytes = fs::file_size(path, error);
    if (error) return e.path + ": cannot read its size: " + error.message();
    if (bytes != e.bytes) {
      return e.path + ": " + WithThousands(bytes) + " bytes, the manifest says " + WithThousands(e.bytes);
    }
    try {
      if (FileSha256(path.string()) != e.sha256) return e.path + ": its content differs from the manifest's digest";
    } catch (const UserError& unreadable) {
      return unreadable.what();
    }
  }
  return "";
}

}  // namespace grain
