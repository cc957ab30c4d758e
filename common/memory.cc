#include "common/memory.h"

#include <malloc.h>

namespace grain {

void RetainFreedMemory() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);  // large blocks from the heap, not fresh mappings
  mallopt(M_TRIM_THRESHOLD, -1);       // never give the heap's top back
}

}  // namespace grain
