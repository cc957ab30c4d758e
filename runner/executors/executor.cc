#include "runner/executors/executor.h"

#include "runner/executors/batch.h"
#include "runner/executors/gridengine.h"
#include "runner/executors/local.h"
#include "runner/executors/slurm.h"

namespace grain {

std::unique_ptr<Executor> MakeExecutor(const ExecutorConfig& config) {
  switch (config.kind) {
    case ExecutorKind::kSlurm:
      return MakeBatchExecutor(MakeSlurmScheduler(), config);
    case ExecutorKind::kGridEngine:
      return MakeBatchExecutor(MakeGridEngineScheduler(), config);
    case ExecutorKind::kLocal:
      break;
  }
  return MakeLocalExecutor();
}

std::unique_ptr<Executor> SubmittedExecutor(const std::string& study_folder) {
  for (const auto& [kind, name] : EnumNames<ExecutorKind>::kNames) {
    if (kind != ExecutorKind::kLocal && HasSubmissions(study_folder, name)) {
      ExecutorConfig config;
      config.kind = kind;
      return MakeExecutor(config);
    }
  }
  return MakeLocalExecutor();
}

}  // namespace grain
