#include "common/parallel.h"

#include <omp.h>

#include "common/error.h"

namespace grain {

void SetThreadCount(int n) {
  GRAIN_CHECK(n >= 1);
  omp_set_num_threads(n);
}

int ThreadCount() { return omp_get_max_threads(); }

}  // namespace grain
