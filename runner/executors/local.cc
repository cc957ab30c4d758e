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
#include <thread>

#include <nlohmann/json.hpp>
#include <sys/file.h>

#include "common/error.h"
#include "common/timestamp.h"
#include "runner/pipeline/provenance.h"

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

StageReport RunStage(Stage stage_id, const std::vector<StageJob>& jobs, const Store& store,
                     const ExecutorOptions& options) {
  const std::string stage = ToString(stage_id);  // the store's folder, and the name in progress lines
  const auto start = Clock::now();
  StageReport report;
  report.total = static_cast<int>(jobs.size());
  std::vector<const StageJob*> pending;
  for (const StageJob& job : jobs) {
    GRAIN_CHECK(job.stage == stage_id);
    // A forced job is redone; its complete folder is replaced only when the new one is.
    if (!options.force && store.IsComplete(stage, job.hash)) {
      ++report.skipped;
    } else {
      pending.push_back(&job);
    }
  }
  std::mutex mutex;
  std::atomic<size_t> next{0};
  int done = 0;
  const int workers = std::max(1, std::min<int>(options.jobs, static_cast<int>(pending.size())));
  const int threads_per_job = std::max(1, options.threads / workers);
  const auto show = [&](const StageJob& job, const std::string& status) {
    // Called with the mutex held.
    ++done;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    const double rate = done / std::max(elapsed, 1e-9);
    const double eta = (pending.size() - done) / std::max(rate, 1e-9);
    if (options.progress_bar) {
      const int width = 30, filled = static_cast<int>(width * done / std::max<size_t>(pending.size(), 1));
      std::fprintf(stderr, "\r%-9s [%s%s] %d/%zu  %.2f jobs/s  ETA %.0f s   ", stage.c_str(),
                   std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done, pending.size(),
                   rate, eta);
      if (done == static_cast<int>(pending.size())) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "%s %s: %d/%zu %s %s (%.1f s elapsed, ETA %.0f s)\n", UtcTimestamp().c_str(), stage.c_str(),
                   done, pending.size(), job.label.c_str(), status.c_str(), elapsed, eta);
    }
    std::fflush(stderr);
  };
  // The jobs running now (their label and folder), for the progress display.
  std::map<size_t, std::pair<std::string, std::string>> running;
  std::condition_variable wake;
  bool finished = false;
  const auto monitor = [&]() {
    std::unique_lock<std::mutex> lock(mutex);
    std::map<std::string, std::string> shown;  // folder -> the line shown last
    const auto interval = std::chrono::duration<double>(options.progress_seconds);
    while (!finished) {
      wake.wait_for(lock, interval);
      if (finished) break;
      for (const auto& [index, job] : running) {
        const std::string line = LastLine(std::filesystem::path(job.second) / "job.log");
        if (line.empty() || shown[job.second] == line) continue;
        shown[job.second] = line;
        std::fprintf(stderr, "%s%s %s: running %s: %s\n", options.progress_bar ? "\r" : "", UtcTimestamp().c_str(),
                     stage.c_str(), job.first.c_str(), line.c_str());
      }
      std::fflush(stderr);
    }
  };
  // Jobs another process held when first tried (a second run on the same store): taken up
  // again once this run's other jobs are done, waiting for that process to let go.
  std::vector<size_t> deferred;
  const auto run = [&](size_t index, std::unique_ptr<JobClaim> claim) {
    const StageJob& job = *pending[index];
    std::string status, message;
    try {
      if (!claim) claim = store.Claim(stage, job.hash, /*wait=*/true);
      if (!options.force && store.IsComplete(stage, job.hash)) {
        std::lock_guard<std::mutex> lock(mutex);
        ++report.skipped;
        show(job, "done by another run");
        return;
      }
      const std::string folder = store.BeginStage(stage, job.hash);
      const std::filesystem::path log_path = std::filesystem::path(folder) / "job.log";
      {
        // Appended: a resumed job's folder holds the killed attempt's log (Store::BeginStage).
        std::ofstream log(log_path.string(), std::ios::app);
        log << UtcTimestamp() << " start " << stage << " " << job.hash << " " << job.label << " threads "
            << threads_per_job << (options.note.empty() ? "" : ", " + options.note) << "\n";
      }
      if (!options.attach_log.empty() && std::filesystem::exists(options.attach_log)) {
        std::error_code error;  // a log not linked is no reason to fail the job
        std::filesystem::create_hard_link(options.attach_log, std::filesystem::path(folder) / options.attach_as, error);
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        running[index] = {job.label, folder};
      }
      const auto job_start = Clock::now();
      std::string summary;
      try {
        summary = job.run(folder);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        running.erase(index);
        throw;
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        running.erase(index);
      }
      status = nlohmann::json::parse(summary).value("status", "ok");
      if (status != "ok") message = job.label + ": " + nlohmann::json::parse(summary).value("reason", "");
      {
        // Appended: the job may have written its own progress lines in between. The
        // report reads the job's wall time from this line (StoredJobSeconds).
        std::ofstream log(log_path.string(), std::ios::app);
        log << UtcTimestamp() << " end status " << status << " after "
            << std::chrono::duration<double>(Clock::now() - job_start).count() << " s\n";
      }
      store.CompleteStage(stage, job.hash, folder, summary);
    } catch (const std::exception& e) {
      status = "error";
      message = job.label + ": " + e.what();
    }
    std::lock_guard<std::mutex> lock(mutex);
    if (status == "ok") {
      ++report.ok;
    } else if (status == "error") {
      ++report.errors;
      report.messages.push_back("error (not stored, retried next run): " + message);
    } else {
      ++report.failed;
      report.messages.push_back("failed (recorded): " + message);
    }
    show(job, status);
  };
  const auto work = [&]() {
    omp_set_num_threads(threads_per_job);
    while (true) {
      const size_t index = next++;
      if (index < pending.size()) {
        std::unique_ptr<JobClaim> claim;
        try {
          claim = store.Claim(stage, pending[index]->hash, /*wait=*/false);
        } catch (const UserError&) {
          // run() claims again and records the error.
        }
        if (claim == nullptr) {
          std::lock_guard<std::mutex> lock(mutex);
          deferred.push_back(index);
          continue;
        }
        run(index, std::move(claim));
        continue;
      }
      size_t waiting = 0;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (deferred.empty()) return;
        waiting = deferred.back();
        deferred.pop_back();
      }
      run(waiting, nullptr);
    }
  };
  std::thread display;
  if (options.progress_seconds > 0 && !pending.empty()) display = std::thread(monitor);
  std::vector<std::thread> threads;
  for (int w = 1; w < workers; ++w) threads.emplace_back(work);
  work();
  for (std::thread& thread : threads) thread.join();
  if (display.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      finished = true;
    }
    wake.notify_all();
    display.join();
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return report;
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
    for (Stage stage : graph.stages) {
      const std::vector<StageJob>& jobs = graph.Of(stage);
      ExecutorOptions options;
      options.jobs = submission.jobs;
      options.threads = submission.threads;
      // Forcing a stage forces the stages after it, which read its outputs.
      forcing = forcing || Forced(submission, stage);
      options.force = forcing;
      options.progress_bar = isatty(fileno(stderr));
      const StageReport report = RunStage(stage, jobs, store, options);
      std::fprintf(stderr, "%s: %d jobs, %d already in the store, %d ok, %d failed, %d errors, %.1f s\n",
                   ToString(stage).c_str(), report.total, report.skipped, report.ok, report.failed, report.errors,
                   report.seconds);
      for (const std::string& message : report.messages) std::fprintf(stderr, "  %s\n", message.c_str());
      StageRecord ran{ToString(stage), report.total,  report.skipped, report.ok,
                      report.failed,   report.errors, report.seconds, {}};
      for (const StageJob& job : jobs) ran.paths.push_back(JobFolder(store, job));
      record.stages.push_back(std::move(ran));
      if (report.errors > 0 || (stage == Stage::kDataset && report.failed > 0)) {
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
