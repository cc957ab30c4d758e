#include "runner/executors/local.h"

#include <fcntl.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <sys/file.h>

#include "common/error.h"
#include "common/timestamp.h"
#include "runner/pipeline/provenance.h"
#include "runner/pipeline/stage_graph.h"

namespace grain {
namespace {

using Clock = std::chrono::steady_clock;

// The last non-empty line of a text file ("" when there is none).
std::string LastLine(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return last;
}

}  // namespace

namespace {

// One stage's run: its pending jobs, the workers taking them one by one, the progress they
// show, and the report they fill (every member after the constructor guarded by `mutex_`).
class StageRun {
 public:
  StageRun(Stage stage, const std::vector<StageJob>& jobs, const Store& store, const ExecutorOptions& options)
      : stage_(ToString(stage)), store_(store), options_(options) {
    report_.name = stage_;
    report_.jobs = static_cast<int>(jobs.size());
    for (const StageJob& job : jobs) {
      GRAIN_CHECK(job.stage == stage);
      report_.paths.push_back(JobFolder(store, job));
      // A forced job is redone; its complete folder is replaced only when the new one is.
      if (Held(job)) {
        ++report_.skipped;
      } else {
        pending_.push_back(&job);
      }
    }
    workers_ = std::max(1, std::min<int>(options.jobs, static_cast<int>(pending_.size())));
    threads_per_job_ = std::max(1, options.threads / workers_);
  }

  // The store holds the job as this run needs it: its records, or its outputs too when a
  // later job reads them (`redo`). A forced job is never held.
  bool Held(const StageJob& job) const {
    if (options_.force) return false;
    return options_.redo.count(job.hash) > 0 ? store_.IsWhole(stage_, job.hash) : store_.IsComplete(stage_, job.hash);
  }

  StageRecord Run() {
    std::thread display;
    if (options_.progress_seconds > 0 && !pending_.empty()) display = std::thread([this] { Monitor(); });
    std::vector<std::thread> threads;
    for (int w = 1; w < workers_; ++w) threads.emplace_back([this] { Work(); });
    Work();
    for (std::thread& thread : threads) thread.join();
    if (display.joinable()) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        finished_ = true;
      }
      wake_.notify_all();
      display.join();
    }
    report_.seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    return report_;
  }

 private:
  // A job ended (or was found done): the progress line or bar. Called with the mutex held.
  void Show(const StageJob& job, const std::string& status) {
    ++done_;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double rate = done_ / std::max(elapsed, 1e-9);
    const double eta = (pending_.size() - done_) / std::max(rate, 1e-9);
    if (options_.progress_bar) {
      const int width = 30, filled = static_cast<int>(width * done_ / std::max<size_t>(pending_.size(), 1));
      std::fprintf(stderr, "\r%-9s [%s%s] %d/%zu  %.2f jobs/s  ETA %.0f s   ", stage_.c_str(),
                   std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done_, pending_.size(),
                   rate, eta);
      if (done_ == static_cast<int>(pending_.size())) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "%s %s: %d/%zu %s %s (%.1f s elapsed, ETA %.0f s)\n", UtcTimestamp().c_str(), stage_.c_str(),
                   done_, pending_.size(), job.label.c_str(), status.c_str(), elapsed, eta);
    }
    std::fflush(stderr);
  }

  // Every progress_seconds, the last line of each running job's job.log when it changed.
  void Monitor() {
    std::unique_lock<std::mutex> lock(mutex_);
    std::map<std::string, std::string> shown;  // folder -> the line shown last
    const auto interval = std::chrono::duration<double>(options_.progress_seconds);
    while (!finished_) {
      wake_.wait_for(lock, interval);
      if (finished_) break;
      for (const auto& [index, job] : running_) {
        const std::string line = LastLine(std::filesystem::path(job.second) / "job.log");
        if (line.empty() || shown[job.second] == line) continue;
        shown[job.second] = line;
        std::fprintf(stderr, "%s%s %s: running %s: %s\n", options_.progress_bar ? "\r" : "", UtcTimestamp().c_str(),
                     stage_.c_str(), job.first.c_str(), line.c_str());
      }
      std::fflush(stderr);
    }
  }

  // Runs claimed job `index` in its store folder, with its job.log's start and end lines,
  // and stores it; returns its status ("ok" or "failed") and *message when failed.
  std::string RunInFolder(size_t index, std::string* message) {
    const StageJob& job = *pending_[index];
    const std::string folder = store_.BeginStage(stage_, job.hash);
    const std::filesystem::path log_path = std::filesystem::path(folder) / "job.log";
    {
      // Appended: a resumed job's folder holds the killed attempt's log (Store::BeginStage).
      std::ofstream log(log_path.string(), std::ios::app);
      log << UtcTimestamp() << " start " << stage_ << " " << job.hash << " " << job.label << " threads "
          << threads_per_job_ << (options_.note.empty() ? "" : ", " + options_.note) << "\n";
    }
    if (!options_.attach_log.empty() && std::filesystem::exists(options_.attach_log)) {
      std::error_code error;  // a log not linked is no reason to fail the job
      std::filesystem::create_hard_link(options_.attach_log, std::filesystem::path(folder) / options_.attach_as, error);
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      running_[index] = {job.label, folder};
    }
    const auto job_start = Clock::now();
    std::optional<StageSummary> summary;
    try {
      summary = job.run(folder);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      running_.erase(index);
      throw;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      running_.erase(index);
    }
    const SummaryHeader& header = HeaderOf(*summary);
    const std::string status = ToString(header.status);
    if (!header.ok()) *message = job.label + ": " + header.reason;
    {
      // Appended: the job may have written its own progress lines in between. The
      // report reads the job's wall time from this line (StoredJobSeconds).
      std::ofstream log(log_path.string(), std::ios::app);
      log << UtcTimestamp() << " end status " << status << " after "
          << std::chrono::duration<double>(Clock::now() - job_start).count() << " s\n";
    }
    store_.CompleteStage(stage_, job.hash, folder, SummaryJson(*summary));
    return status;
  }

  // Job `index`, claimed (or claimed here, waiting for another process to let go), and its
  // outcome in the report: ok, failed (stored) or an error (not stored, retried next run).
  void RunJob(size_t index, std::unique_ptr<JobClaim> claim) {
    const StageJob& job = *pending_[index];
    std::string status, message;
    try {
      if (!claim) claim = store_.Claim(stage_, job.hash, /*wait=*/true);
      if (Held(job)) {
        std::lock_guard<std::mutex> lock(mutex_);
        ++report_.skipped;
        Show(job, "done by another run");
        return;
      }
      // Never served, never lost: a damaged folder moves aside (with the claim held) for a
      // person to look at, and the job is done again.
      const StoredJob stored = store_.Check(stage_, job.hash);
      if (stored.state == StoredState::kDamaged) {
        const std::string aside = store_.SetAside(stage_, job.hash);
        std::lock_guard<std::mutex> lock(mutex_);
        report_.messages.push_back("damaged in the store (" + stored.why + "), set aside as " + aside +
                                   " and redone: " + job.label);
      }
      status = RunInFolder(index, &message);
    } catch (const std::exception& e) {
      status = "error";
      message = job.label + ": " + e.what();
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (status == "ok") {
      ++report_.ok;
    } else if (status == "error") {
      ++report_.errors;
      report_.messages.push_back("error (not stored, retried next run): " + message);
    } else {
      ++report_.failed;
      report_.messages.push_back("failed (recorded): " + message);
    }
    Show(job, status);
  }

  // A worker: the next pending job it can claim at once; then those another process held
  // when first tried (a second run on the same store), waiting for it to let go.
  void Work() {
    omp_set_num_threads(threads_per_job_);
    while (true) {
      const size_t index = next_++;
      if (index < pending_.size()) {
        std::unique_ptr<JobClaim> claim;
        try {
          claim = store_.Claim(stage_, pending_[index]->hash, /*wait=*/false);
        } catch (const UserError&) {
          // RunJob claims again and records the error.
        }
        if (claim == nullptr) {
          std::lock_guard<std::mutex> lock(mutex_);
          deferred_.push_back(index);
          continue;
        }
        RunJob(index, std::move(claim));
        continue;
      }
      size_t waiting = 0;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (deferred_.empty()) return;
        waiting = deferred_.back();
        deferred_.pop_back();
      }
      RunJob(waiting, nullptr);
    }
  }

  const std::string stage_;  // the store's folder, and the name in progress lines
  const Store& store_;
  const ExecutorOptions& options_;
  const Clock::time_point start_ = Clock::now();
  StageRecord report_;
  std::vector<const StageJob*> pending_;
  int workers_ = 1, threads_per_job_ = 1;
  std::mutex mutex_;
  std::atomic<size_t> next_{0};
  int done_ = 0;
  std::map<size_t, std::pair<std::string, std::string>> running_;  // index -> label, folder
  std::condition_variable wake_;
  bool finished_ = false;
  std::vector<size_t> deferred_;
};

}  // namespace

StageRecord RunStage(Stage stage, const std::vector<StageJob>& jobs, const Store& store,
                     const ExecutorOptions& options) {
  return StageRun(stage, jobs, store, options).Run();
}

namespace {

bool Forced(const Submission& submission, Stage stage) {
  return std::find(submission.force.begin(), submission.force.end(), ToString(stage)) != submission.force.end();
}

class LocalExecutor final : public Executor {
 public:
  std::string Name() const override { return "local"; }

  // The stages in order into the store, what each did in the record, then the record and the
  // report. The exit code is 1 when a job could not be done (the stages after it are not
  // run) or no usable dataset came out.
  int Submit(const Submission& submission) override {
    const StudyFile& file = *submission.file;
    const StageGraph& graph = *submission.graph;
    const Store& store = *submission.store;
    StudyRecord record;
    record.study = file.study.name;
    record.config = submission.config;
    record.provenance = CurrentProvenance(submission.threads, file.study.dataset.seed);
    int exit_code = 0;
    bool forcing = false;
    const WorkList work = JobsToRun(graph, store, submission.force);
    for (Stage stage : graph.stages) {
      const std::vector<StageJob>& jobs = graph.Of(stage);
      ExecutorOptions options;
      options.jobs = submission.jobs;
      options.threads = submission.threads;
      // Forcing a stage forces the stages after it, which read its outputs.
      forcing = forcing || Forced(submission, stage);
      options.force = forcing;
      for (const auto& [hash, entry] : work.jobs[static_cast<size_t>(stage)]) {
        if (entry.needed_outputs) options.redo.insert(hash);
      }
      options.progress_bar = isatty(fileno(stderr));
      StageRecord ran = RunStage(stage, jobs, store, options);
      std::fprintf(stderr, "%s: %d jobs, %d already in the store, %d ok, %d failed, %d errors, %.1f s\n",
                   ran.name.c_str(), ran.jobs, ran.skipped, ran.ok, ran.failed, ran.errors, ran.seconds);
      for (const std::string& message : ran.messages) std::fprintf(stderr, "  %s\n", message.c_str());
      const bool stop = ran.errors > 0 || (stage == Stage::kDataset && ran.failed > 0);
      record.stages.push_back(std::move(ran));
      if (stop) {
        exit_code = 1;  // later stages need these outputs; or no usable dataset
        break;
      }
    }
    const int finished = FinishStudy(file, graph, store, submission.out, submission.sets, record);
    return exit_code != 0 ? exit_code : finished;
  }

  std::map<std::string, QueuedTask> Status(const std::string& /*study_folder*/, const StageGraph& graph,
                                           const Store& store) const override {
    std::map<std::string, QueuedTask> running;
    for (Stage stage : graph.stages) {
      for (const StageJob& job : graph.Of(stage)) {
        if (!JobComplete(store, job) && Claimed(store, job)) {
          running[ToString(stage) + "/" + job.hash] = {ToString(stage), job.hash, "", QueueState::kRunning, ""};
        }
      }
    }
    return running;
  }

  int Cancel(const std::string& study_folder) const override {
    std::printf(
        "%s: no batch submission to cancel (a local `grain run` stops with Ctrl-C; what it finished "
        "stays in the store)\n",
        study_folder.c_str());
    return 0;
  }

  void Cost(const StudyFile&, const StageGraph&, const Store&) const override {}
};

}  // namespace

std::unique_ptr<Executor> MakeLocalExecutor() { return std::make_unique<LocalExecutor>(); }

bool Claimed(const Store& store, const StageJob& job) {
  const std::filesystem::path lock = std::filesystem::path(store.root()) / ToString(job.stage) / (".lock-" + job.hash);
  const int fd = open(lock.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = flock(fd, LOCK_SH | LOCK_NB) != 0;
  close(fd);  // releases the shared lock if taken
  return held;
}

}  // namespace grain
