#pragma once
// What every summary records about where its numbers came from (docs/architecture.md,
// "The store and the records"; CONTRIBUTING.md, habit 8): version, git commit, build type,
// CPU, threads, dependency versions, schema.
#include <string>

#include "formats/records.h"

namespace grain {

// This process's provenance, with `threads` and `seed`.
Provenance CurrentProvenance(int threads, unsigned long long seed);

}  // namespace grain
