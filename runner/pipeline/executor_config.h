#pragma once
// How a study's jobs are run (docs/architecture.md, "Executors"): the optional `executor:`
// section of a study, read strictly like every other section, and the `grain run` flags of
// the same names, which override it.
//
//   executor:
//     kind: slurm          # local (default) or slurm
//     partition: cpu
//     account: lab
//     max_parallel: 8      # array tasks of one stage at once (0: as many as Slurm allows)
//     time_factor: 3       # --time = the job's estimate x this, at least min_minutes
//     threads_per_job: 2   # --cpus-per-task, and the threads each job computes with
//     sbatch_args: "--qos=normal --constraint=avx512"
//     command_timeout: 120 # s one scheduler command may take
#include <string>

#include "common/fields.h"

namespace grain {

// local: this machine; the others are batch schedulers (runner/executors/batch.h).
enum class ExecutorKind { kLocal, kSlurm, kGridEngine };
template <>
struct EnumNames<ExecutorKind> {
  static constexpr std::pair<ExecutorKind, const char*> kNames[] = {
      {ExecutorKind::kLocal, "local"}, {ExecutorKind::kSlurm, "slurm"}, {ExecutorKind::kGridEngine, "gridengine"}};
};

struct ExecutorConfig {
  ExecutorKind kind = ExecutorKind::kLocal;
  std::string partition;         // sbatch --partition, qsub -q ("": the cluster's default)
  std::string account;           // sbatch --account, qsub -P ("": the user's default)
  int max_parallel = 0;          // a stage's array tasks running at once (--array=...%N; 0: no limit)
  double time_factor = 3;        // each task's --time: the stage's largest estimate x this
  int min_minutes = 10;          // and at least this many minutes
  int max_minutes = 0;           // and at most this many (a partition's MaxTime; 0: no cap): a longer
                                 // train job runs in attempts, each resuming from the last saved state
  int threads_per_job = 1;       // --cpus-per-task, and each job's thread count
  double memory_factor = 2;      // --mem: the job's memory estimate x this, at least 512 MB
  bool requeue = true;           // --requeue: a task killed by a node failure or preemption runs again
  std::string sbatch_args;       // more options of the submit command (sbatch, qsub), separated by spaces
  double poll_seconds = 30;      // --wait: how often the queue is read
  double command_timeout = 120;  // s one scheduler command (sbatch, squeue, scancel, ...) may take

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("kind", self.kind,
            "local (this machine), slurm (sbatch arrays chained by dependencies) or gridengine (qsub -t arrays "
            "chained by -hold_jid)");
    v.Field("partition", self.partition, "Slurm partition or Grid Engine queue (empty: the cluster's default)");
    v.Field("account", self.account, "Slurm account or Grid Engine project (empty: the user's default)");
    v.Field("max_parallel", self.max_parallel, "array tasks of a stage running at once (0: no limit)",
            Bounds::AtLeast(0));
    v.Field("time_factor", self.time_factor, "each task's time limit is its stage's largest estimate times this",
            Bounds::Open(0, 1000));
    v.Field("min_minutes", self.min_minutes, "the shortest time limit a task is given, in minutes", Bounds::AtLeast(1));
    v.Field("max_minutes", self.max_minutes,
            "the longest time limit a task is given, in minutes (0: no cap); a train job that needs longer is "
            "resubmitted and resumes from its saved state",
            Bounds::AtLeast(0));
    v.Field("threads_per_job", self.threads_per_job, "cores per task (--cpus-per-task) and each job's threads",
            Bounds::Closed(1, 1024));
    v.Field("memory_factor", self.memory_factor, "each task's --mem is its memory estimate times this",
            Bounds::Closed(1, 1000));
    v.Field("requeue", self.requeue, "let the scheduler run a task again after a node failure or preemption");
    v.Field("sbatch_args", self.sbatch_args,
            "further options of the scheduler's submit command (sbatch, qsub), separated by spaces");
    v.Field("poll_seconds", self.poll_seconds, "how often --wait reads the queue, in seconds", Bounds::AtLeast(0.1));
    v.Field("command_timeout", self.command_timeout,
            "seconds a scheduler command (sbatch, squeue, scancel, qsub, ...) may take before it is stopped; "
            "queries and cancels are then asked again (4 times in all), a submission is not",
            Bounds::Closed(1, 86400));
  }
};

}  // namespace grain
