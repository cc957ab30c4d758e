#pragma once
// The outcome of a unit of work, as every library result and every stored summary says it:
// ok, or failed numerically (recorded, and the batch goes on). Names: "ok", "failed".
#include <utility>

#include "common/fields.h"

namespace grain {

enum class JobStatus { kOk, kFailed };
template <>
struct EnumNames<JobStatus> {
  static constexpr std::pair<JobStatus, const char*> kNames[] = {{JobStatus::kOk, "ok"},
                                                                 {JobStatus::kFailed, "failed"}};
};

}  // namespace grain
