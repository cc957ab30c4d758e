#pragma once
// The content-addressed store of stage outputs (docs/architecture.md, "The store and the records"):
// <out>/store/<stage>/<hash>/, complete when it holds summary.json. A stage writes into a
// temporary folder beside it and renames it when done, so a killed stage never looks
// complete; the next run removes what it left and does the work again.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace grain {

constexpr int kStoreSchemaVersion = 1;  // part of every hash: a new layout, new folders

// 64-bit FNV-1a of the parts (each terminated), as 16 hex digits.
std::string ContentHash(const std::vector<std::string>& parts);

// The wall time in seconds the executor measured for the job whose folder this is: the
// number of the last "<time> end status <status> after <seconds> s" line of its job.log
// (the executor appends it when the job returns). NaN when the log has none.
double StoredJobSeconds(const std::string& folder);

// A process's exclusive claim on one job (an flock on <stage>/.lock-<hash>), so that two
// runs on the same store never do the same job at once. Released when destroyed, and by the
// kernel when the process dies (kill -9 leaves no stale claim).
class JobClaim {
 public:
  explicit JobClaim(int fd) : fd_(fd) {}
  ~JobClaim();
  JobClaim(const JobClaim&) = delete;
  JobClaim& operator=(const JobClaim&) = delete;

 private:
  int fd_;
};

class Store {
 public:
  explicit Store(std::string root);  // <out>/store

  std::string StagePath(const std::string& stage, const std::string& hash) const;
  bool IsComplete(const std::string& stage, const std::string& hash) const;

  // Claims the job: at once (nullptr when another process holds it), or with `wait`, once
  // the other process lets go. Check IsComplete after claiming: the other may have done it.
  std::unique_ptr<JobClaim> Claim(const std::string& stage, const std::string& hash, bool wait) const;

  // A fresh temporary folder for the stage's output, named for this process. Called with the
  // job's claim held, so every other temporary folder of the job is a run that no longer
  // holds it: killed (even while its process is not yet reaped, or its pid is reused) or
  // ended. They are removed, and the newest one's resume/ folder (a train job's saved
  // state) moves into the new folder with its job.log.
  std::string BeginStage(const std::string& stage, const std::string& hash) const;
  // Writes summary.json into `temporary` and renames it to the stage's path. A complete
  // folder already there (forced rerun) is replaced.
  void CompleteStage(const std::string& stage, const std::string& hash, const std::string& temporary,
                     const std::string& summary_json) const;

  const std::string& root() const { return root_; }

 private:
  std::string root_;
};

}  // namespace grain
