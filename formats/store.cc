#include "formats/store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>

#include <sys/file.h>

#include "common/error.h"
#include "common/timestamp.h"
#include "formats/manifest.h"

namespace grain {

namespace fs = std::filesystem;

std::string ContentHash(const std::vector<std::string>& parts) {
  uint64_t hash = 14695981039346656037ull;
  const auto mix = [&hash](unsigned char byte) {
    hash ^= byte;
    hash *= 1099511628211ull;
  };
  for (const std::string& part : parts) {
    for (unsigned char c : part) mix(c);
    mix(0);
  }
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

double StoredJobSeconds(const std::string& folder) {
  std::ifstream log(fs::path(folder) / "job.log");
  double seconds = std::nan("");
  std::string line;
  while (std::getline(log, line)) {
    const size_t end = line.find(" end status ");
    const size_t after = line.rfind(" after ");
    if (end == std::string::npos || after == std::string::npos || after < end) continue;
    char* stop = nullptr;
    const double value = std::strtod(line.c_str() + after + 7, &stop);
    if (stop != line.c_str() + after + 7 && std::string(stop) == " s") seconds = value;
  }
  return seconds;
}

JobClaim::~JobClaim() { close(fd_); }  // closing the descriptor releases the flock

struct Store::Verified {
  std::mutex mutex;
  std::set<std::string> whole;  // "<stage>/<hash>"
};

Store::Store(std::string root) : root_(std::move(root)), verified_(std::make_shared<Verified>()) {}

std::unique_ptr<JobClaim> Store::Claim(const std::string& stage, const std::string& hash, bool wait) const {
  const fs::path folder = fs::path(root_) / stage;
  std::error_code error;
  fs::create_directories(folder, error);
  // The lock file stays: removing it could let a waiter lock a file no longer in the folder.
  const fs::path path = folder / (".lock-" + hash);
  const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw UserError(path.string() + ": cannot create the job's lock file: " + std::strerror(errno));
  int result;
  do {
    result = flock(fd, LOCK_EX | (wait ? 0 : LOCK_NB));
  } while (result != 0 && errno == EINTR);
  if (result != 0) {
    const int reason = errno;
    close(fd);
    if (reason == EWOULDBLOCK) return nullptr;
    throw UserError(path.string() + ": cannot lock the job: " + std::strerror(reason));
  }
  return std::make_unique<JobClaim>(fd);
}

std::string Store::StagePath(const std::string& stage, const std::string& hash) const {
  return (fs::path(root_) / stage / hash).string();
}

StoredJob Store::Check(const std::string& stage, const std::string& hash) const {
  const std::string key = stage + "/" + hash;
  {
    std::lock_guard<std::mutex> lock(verified_->mutex);
    if (verified_->whole.count(key) > 0) return {StoredState::kWhole, ""};
  }
  const fs::path folder = StagePath(stage, hash);
  std::error_code error;
  if (!fs::exists(fs::symlink_status(folder, error))) return {StoredState::kAbsent, ""};
  // A link to a job's folder is one; a link to nothing is in the way (set aside, redone).
  const fs::file_status status = fs::status(folder, error);
  if (!fs::exists(status)) return {StoredState::kDamaged, "a link to nothing"};
  if (!fs::is_directory(status)) return {StoredState::kDamaged, "not a folder"};
  const bool summary = fs::is_regular_file(folder / "summary.json", error);
  Manifest manifest;
  try {
    if (!ReadManifest(folder.string(), &manifest)) {
      // Written before manifests (or its manifest deleted): its summary is all it vouches for.
      if (!summary) return {StoredState::kDamaged, "no summary.json and no manifest"};
      return {StoredState::kRecordsOnly, "no manifest (written before manifests, or pruned by hand)"};
    }
  } catch (const UserError& e) {
    return {StoredState::kDamaged, e.what()};
  }
  const bool lists_summary = std::any_of(manifest.files.begin(), manifest.files.end(),
                                         [](const ManifestEntry& e) { return e.path == "summary.json"; });
  if (!lists_summary) return {StoredState::kDamaged, "its manifest does not list summary.json"};
  const std::string wrong = VerifyManifest(folder.string(), manifest);
  if (!wrong.empty()) return {StoredState::kDamaged, wrong};
  if (manifest.pruned) {
    std::string left;
    for (const ManifestEntry& e : manifest.left_out) left += (left.empty() ? "" : ", ") + e.path;
    return {StoredState::kRecordsOnly, "pruned: " + (left.empty() ? "its outputs were left out" : left + " left out")};
  }
  std::lock_guard<std::mutex> lock(verified_->mutex);
  verified_->whole.insert(key);
  return {StoredState::kWhole, ""};
}

bool Store::IsComplete(const std::string& stage, const std::string& hash) const {
  const StoredState state = Check(stage, hash).state;
  return state == StoredState::kWhole || state == StoredState::kRecordsOnly;
}

bool Store::IsWhole(const std::string& stage, const std::string& hash) const {
  return Check(stage, hash).state == StoredState::kWhole;
}

std::string Store::SetAside(const std::string& stage, const std::string& hash) const {
  const fs::path folder = StagePath(stage, hash);
  std::string stamp = UtcTimestamp();
  std::replace(stamp.begin(), stamp.end(), ':', '-');
  fs::path aside = fs::path(root_) / stage / (".damaged-" + hash + "-" + stamp);
  std::error_code error;
  for (int n = 1; fs::exists(aside, error); ++n) {
    aside = fs::path(root_) / stage / (".damaged-" + hash + "-" + stamp + "-" + std::to_string(n));
  }
  fs::rename(folder, aside, error);
  if (error) throw UserError(folder.string() + ": cannot set the damaged job aside: " + error.message());
  std::lock_guard<std::mutex> lock(verified_->mutex);
  verified_->whole.erase(stage + "/" + hash);
  return aside.string();
}

uint64_t Store::Prune(const std::string& stage, const std::string& hash) const {
  const fs::path folder = StagePath(stage, hash);
  const StoredJob stored = Check(stage, hash);
  if (stored.state == StoredState::kAbsent || stored.state == StoredState::kDamaged) {
    throw UserError(folder.string() + ": not pruned: " +
                    (stored.state == StoredState::kAbsent ? std::string("no such job") : "damaged: " + stored.why));
  }
  Manifest manifest;
  const bool listed = ReadManifest(folder.string(), &manifest);
  // What it holds now (a folder from before manifests: what it holds is all that is known).
  const Manifest present = ManifestOf(folder.string());
  Manifest pruned;
  pruned.pruned = true;
  if (listed) pruned.left_out = manifest.left_out;
  uint64_t removed = 0;
  for (const ManifestEntry& e : present.files) {
    (e.path == "summary.json" ? pruned.files : pruned.left_out).push_back(e);
    if (e.path != "summary.json") removed += e.bytes;
  }
  std::sort(pruned.left_out.begin(), pruned.left_out.end(),
            [](const ManifestEntry& a, const ManifestEntry& b) { return a.path < b.path; });
  // The pruned manifest first: killed in between, the folder holds more than its manifest
  // lists, which is whole records (files it does not list are not read), never damaged.
  WriteManifest(folder.string(), pruned);
  for (const ManifestEntry& e : pruned.left_out) {
    std::error_code error;
    fs::remove(folder / e.path, error);
    if (error) throw UserError((folder / e.path).string() + ": cannot remove it: " + error.message());
  }
  // Folders the removed files leave empty go too.
  std::vector<fs::path> folders;
  for (const auto& entry : fs::recursive_directory_iterator(folder)) {
    if (entry.is_directory()) folders.push_back(entry.path());
  }
  std::error_code ignored;
  for (auto it = folders.rbegin(); it != folders.rend(); ++it) {
    if (fs::is_empty(*it, ignored)) fs::remove(*it, ignored);
  }
  std::lock_guard<std::mutex> lock(verified_->mutex);
  verified_->whole.erase(stage + "/" + hash);
  return removed;
}

std::vector<std::pair<std::string, std::string>> Store::JobFolders() const {
  std::vector<std::pair<std::string, std::string>> out;
  std::error_code error;
  // Folders only, never links: what a link points at is another store's (a copy made with
  // links must not lose the original's outputs).
  for (const auto& stage : fs::directory_iterator(root_, error)) {
    if (stage.is_symlink() || !stage.is_directory() || stage.path().filename().string().front() == '.') continue;
    for (const auto& job : fs::directory_iterator(stage.path(), error)) {
      const std::string name = job.path().filename().string();
      if (job.is_symlink() || !job.is_directory() || name.size() != 16 ||
          name.find_first_not_of("0123456789abcdef") != std::string::npos) {
        continue;
      }
      out.emplace_back(stage.path().filename().string(), name);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string Store::BeginStage(const std::string& stage, const std::string& hash) const {
  const fs::path folder = fs::path(root_) / stage;
  std::error_code error;
  fs::create_directories(folder, error);
  // Every folder of this job but the one made here is a run's that lost the claim this
  // process holds (Claim): killed, or ended without completing. A pid is no sign of life: a
  // killed process stays a zombie until its parent reaps it, and a pid is reused. What the
  // newest of them kept to be resumed from (its resume/ folder) moves into the new folder.
  const std::string prefix = ".tmp-" + hash + "-";
  std::vector<fs::path> dead;
  fs::path resume;
  fs::file_time_type resume_time;
  for (const auto& entry : fs::directory_iterator(folder, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    dead.push_back(entry.path());
    const fs::path kept = entry.path() / "resume";
    if (!fs::is_directory(kept, error)) continue;
    const fs::file_time_type time = fs::last_write_time(kept, error);
    if (resume.empty() || time > resume_time) {
      resume = kept;
      resume_time = time;
    }
  }
  const fs::path temporary = folder / (prefix + std::to_string(getpid()));
  if (!resume.empty() && resume.parent_path() == temporary) {
    // This process's own earlier folder (a reused pid, as in a container's pid namespace):
    // it steps aside whole, under a name the next run also reads as a killed attempt's.
    const fs::path aside = folder / (prefix + std::to_string(getpid()) + "-aside");
    fs::remove_all(aside, error);
    fs::rename(temporary, aside, error);
    if (error) throw UserError(temporary.string() + ": cannot keep the killed run's state: " + error.message());
    std::replace(dead.begin(), dead.end(), temporary, aside);
    resume = aside / "resume";
  }
  fs::remove_all(temporary, error);
  fs::create_directories(temporary, error);
  if (error) throw UserError(temporary.string() + ": cannot create the stage folder: " + error.message());
  // Moved before the dead folders go: a kill in between leaves the state in one of them or
  // in this folder, both found by the next run.
  if (!resume.empty()) {
    // Its job.log too, which the next attempt appends to: the log tells the whole story.
    fs::rename(resume.parent_path() / "job.log", temporary / "job.log", error);
    fs::rename(resume, temporary / "resume", error);
    if (error) throw UserError(resume.string() + ": cannot move the killed run's state in: " + error.message());
  }
  for (const fs::path& path : dead) {
    if (path != temporary) fs::remove_all(path, error);
  }
  return temporary.string();
}

void Store::CompleteStage(const std::string& stage, const std::string& hash, const std::string& temporary,
                          const std::string& summary_json) const {
  const fs::path summary = fs::path(temporary) / "summary.json";
  {
    std::ofstream out(summary);
    out << summary_json << "\n";
    out.close();
    if (!out) throw UserError(summary.string() + ": cannot write the stage summary");
  }
  // Last: the manifest of what the job wrote, which a later run checks before serving it.
  WriteManifest(temporary, ManifestOf(temporary));
  const fs::path final_path = StagePath(stage, hash);
  std::error_code error;
  // A forced rerun replaces the complete folder: move it aside first, so that the stage
  // is never missing its complete folder for long and never half written.
  fs::path previous;
  if (fs::exists(final_path)) {
    previous = final_path;
    previous += ".old-" + std::to_string(getpid());
    fs::rename(final_path, previous, error);
  }
  fs::rename(temporary, final_path, error);
  if (error) {
    if (IsComplete(stage, hash)) {  // another process completed the same job first
      fs::remove_all(temporary, error);
      return;
    }
    throw UserError(final_path.string() + ": cannot complete the stage: " + error.message());
  }
  if (!previous.empty()) fs::remove_all(previous, error);
  std::lock_guard<std::mutex> lock(verified_->mutex);
  verified_->whole.insert(stage + "/" + hash);
}

}  // namespace grain
