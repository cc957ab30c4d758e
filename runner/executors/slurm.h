#pragma once
// Slurm as a batch scheduler (runner/executors/scheduler.h): `sbatch --array`, dependencies
// `afterok`/`afterany` with `--kill-on-invalid-dep`, `squeue`, `scancel`. scripts/slurm-up.sh
// starts a single-node Slurm on this machine for the tests (ctest label slurm).
#include <memory>

#include "runner/executors/scheduler.h"

namespace grain {

std::unique_ptr<Scheduler> MakeSlurmScheduler();

}  // namespace grain
