#pragma once
// A stored job's manifest (docs/architecture.md, "The store and the records"): every output
// file of the job's folder with its size and SHA-256, written last when the job completes
// and checked when the store serves the job again. Logs (`*.log` at the top of the folder:
// job.log, a batch task's log) are not outputs: they are appended to after the job ends.
// A pruned job (`grain prune`: the copies under results/ keep records only) lists the
// files it left out, so the store knows it can serve the job's records and not its outputs.
#include <cstdint>
#include <string>
#include <vector>

namespace grain {

inline constexpr const char* kManifestFile = "manifest.json";

// The SHA-256 of a file's bytes as 64 lowercase hex digits (what sha256sum prints).
// Throws UserError naming the file when it cannot be read.
std::string FileSha256(const std::string& path);

struct ManifestEntry {
  std::string path;  // relative to the job's folder, '/'-separated
  uint64_t bytes = 0;
  std::string sha256;
};

struct Manifest {
  std::vector<ManifestEntry> files;     // present, in path order
  bool pruned = false;                  // outputs were left out: the job serves its records only
  std::vector<ManifestEntry> left_out;  // what was left out (empty when a copy from before
                                        // manifests was pruned: its list is not known)
};

// The job's output files under `folder` (every regular file but the manifest and the
// top-level logs), with their sizes and digests.
Manifest ManifestOf(const std::string& folder);

// Writes `manifest` as <folder>/manifest.json (whole or not at all).
void WriteManifest(const std::string& folder, const Manifest& manifest);

// Reads <folder>/manifest.json. Returns false when the folder has none; throws UserError
// naming the file when it is not a manifest grain wrote.
bool ReadManifest(const std::string& folder, Manifest* manifest);

// Checks `folder` against its manifest: every listed file present with its size and digest.
// Returns "" when it holds, else what is wrong, naming the file ("model.safetensors: 0 bytes,
// the manifest says 81,920").
std::string VerifyManifest(const std::string& folder, const Manifest& manifest);

}  // namespace grain
