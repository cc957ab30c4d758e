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

#include <sys/file.h>

#include "common/error.h"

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

Store::Store(std::string root) : root_(std::move(root)) {}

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

bool Store::IsComplete(const std::string& stage, const std::string& hash) const {
  return fs::is_regular_file(fs::path(StagePath(stage, hash)) / "summary.json");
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
}

}  // namespace grain
