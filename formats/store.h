#pragma once
// The content-addressed store of stage outputs (docs/architecture.md, "The store and the records"):
// <out>/store/<stage>/<hash>/, complete when it holds summary.json and its manifest
// (formats/manifest.h), written last. A stage writes into a temporary folder beside it and
// renames it when done, so a killed stage never looks complete; the next run removes what
// it left and does the work again. A stored job is served only once its folder matches
// its manifest (Check); a damaged one is set aside and redone.
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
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

// What the store holds of one job.
enum class StoredState {
  kAbsent,       // no folder: the job was never done (or was set aside)
  kWhole,        // every output, as its manifest lists them
  kRecordsOnly,  // its summary and log, not its outputs: pruned (the manifest lists what was
                 // left out), or written before manifests (nothing says what it holds)
  kDamaged,      // an output missing, cut, replaced or changed; or a folder without its summary
};
struct StoredJob {
  StoredState state = StoredState::kAbsent;
  std::string why;  // for kRecordsOnly and kDamaged: what the folder lacks, naming the file
};

class Store {
 public:
  explicit Store(std::string root);  // <out>/store

  std::string StagePath(const std::string& stage, const std::string& hash) const;
  // The job's folder checked against its manifest (every listed file's size and SHA-256).
  // A folder found whole is checked once per Store (and its copies): later calls are free.
  StoredJob Check(const std::string& stage, const std::string& hash) const;
  // Its records (summary.json) can be served: whole, or records only.
  bool IsComplete(const std::string& stage, const std::string& hash) const;
  // Its outputs can be served too.
  bool IsWhole(const std::string& stage, const std::string& hash) const;
  // Moves a damaged job's folder out of the way, to <stage>/.damaged-<hash>-<UTC time>
  // (kept for a person to look at; never read by grain), and returns that path. Called
  // with the job's claim held.
  std::string SetAside(const std::string& stage, const std::string& hash) const;

  // Claims the job: at once (nullptr when another process holds it), or with `wait`, once
  // the other process lets go. Check IsComplete after claiming: the other may have done it.
  std::unique_ptr<JobClaim> Claim(const std::string& stage, const std::string& hash, bool wait) const;

  // A fresh temporary folder for the stage's output, named for this process. Called with the
  // job's claim held, so every other temporary folder of the job is a run that no longer
  // holds it: killed (even while its process is not yet reaped, or its pid is reused) or
  // ended. They are removed, and the newest one's resume/ folder (a train job's saved
  // state) moves into the new folder with its job.log.
  std::string BeginStage(const std::string& stage, const std::string& hash) const;
  // Writes summary.json, then the manifest of every output, into `temporary`, and renames
  // it to the stage's path. A complete folder already there (a forced rerun, a job redone
  // whose outputs were pruned) is replaced.
  void CompleteStage(const std::string& stage, const std::string& hash, const std::string& temporary,
                     const std::string& summary_json) const;

  // Keeps the job's records (summary.json and its logs) and removes its other outputs; the
  // manifest lists what was left out, so that the job is served as records only (what the
  // copies under results/ hold). Returns the number of bytes removed. Throws UserError naming
  // the folder when it is damaged or not complete. Called with the job's claim held.
  uint64_t Prune(const std::string& stage, const std::string& hash) const;
  // The jobs' folders: (stage, hash) of every <stage>/<hash> under the root, in order; links
  // (to another store's folders) are not listed.
  std::vector<std::pair<std::string, std::string>> JobFolders() const;

  const std::string& root() const { return root_; }

 private:
  struct Verified;  // the jobs found whole, shared by the copies of a Store
  std::string root_;
  std::shared_ptr<Verified> verified_;
};

}  // namespace grain
