#pragma once
// Thread count shared by every parallel kernel (OpenMP underneath).

namespace grain {

// Sets the number of threads parallel kernels use; n >= 1.
void SetThreadCount(int n);
// The number of threads parallel kernels use now: --threads, else OMP_NUM_THREADS, else
// all cores.
int ThreadCount();

}  // namespace grain
