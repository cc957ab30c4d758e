#pragma once
// (Son of) Grid Engine as a batch scheduler (runner/executors/scheduler.h): `qsub -t` arrays
// (tasks counted from 1, the script's index is SGE_TASK_ID - 1), `-hold_jid` dependencies,
// `qstat -xml`, `qdel`. scripts/sge-up.sh starts a single-node Grid Engine on this machine
// for the tests (ctest label gridengine).
//
// Grid Engine has no "afterok": a job held on another starts once that one has left the
// queue, however it ended (a task exiting 100 would stay in the queue, in error, holding its
// dependents and the report job for ever). So both kinds of wait are -hold_jid here: a task
// whose input has no result finds it missing and ends as an error, not stored, as the
// batch executor's afterany waits already do.
#include <memory>

#include "runner/executors/scheduler.h"

namespace grain {

std::unique_ptr<Scheduler> MakeGridEngineScheduler();

}  // namespace grain
