// `grain prune OUT`: an out folder's store cut to its records (docs/architecture.md, "The
// store and the records"), as the copies committed under results/ are. Every job keeps its
// summary.json and logs; its other outputs go, and its manifest lists them as left out, so
// that a dry run, the report and compare still read it, and a run redoes it only when a job
// needs one of its outputs.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "formats/manifest.h"
#include "formats/store.h"
#include "runner/cli/commands.h"

namespace grain {

namespace fs = std::filesystem;

namespace {

int RunPrune(const std::string& out) {
  const fs::path root = fs::path(out) / "store";
  std::error_code error;
  if (!fs::is_directory(root, error)) {
    throw UserError(out + ": not an out folder of `grain run` (it has no store/ folder)");
  }
  if (fs::is_symlink(root, error)) {
    throw UserError(root.string() + ": a link to another store; prune a copy of the store itself (cp -rL)");
  }
  const Store store(root.string());
  int pruned = 0, already = 0, skipped = 0;
  uint64_t bytes = 0;
  for (const auto& [stage, hash] : store.JobFolders()) {
    const std::string folder = store.StagePath(stage, hash);
    const std::unique_ptr<JobClaim> claim = store.Claim(stage, hash, /*wait=*/false);
    if (claim == nullptr) {
      std::fprintf(stderr, "%s: not pruned: a run holds it now\n", folder.c_str());
      ++skipped;
      continue;
    }
    // Records only and its manifest says pruned (a damaged one is named by Prune below).
    Manifest manifest;
    if (store.Check(stage, hash).state == StoredState::kRecordsOnly && ReadManifest(folder, &manifest) &&
        manifest.pruned) {
      ++already;
      continue;
    }
    try {
      bytes += store.Prune(stage, hash);
      ++pruned;
    } catch (const UserError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      ++skipped;
    }
  }
  std::printf("%s: %d jobs pruned to their records (%.1f MB removed), %d pruned before, %d not pruned\n",
              root.string().c_str(), pruned, static_cast<double>(bytes) / 1e6, already, skipped);
  return skipped > 0 ? 1 : 0;
}

}  // namespace

Command AddPruneCommand(CLI::App* app) {
  auto out = std::make_shared<std::string>();
  CLI::App* prune = app->add_subcommand(
      "prune",
      "cut an out folder's store to its jobs' records (summaries and logs), in place: what a copy under results/ "
      "holds; the manifests record what was left out");
  prune->add_option("out", *out, "an out folder of `grain run` (run it on a copy)")->required();
  return {prune, [out] { return RunPrune(*out); }};
}

}  // namespace grain
