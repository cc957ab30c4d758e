#include "common/error.h"

#include <cstdio>
#include <cstdlib>

namespace grain {

void CheckFailed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "grain: internal check failed: %s at %s:%d\n", condition, file, line);
  std::abort();
}

}  // namespace grain
