#include "common/memory.h"

#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

#include "common/error.h"

namespace grain {

void RetainFreedMemory() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);  // large blocks from the heap, not fresh mappings
  mallopt(M_TRIM_THRESHOLD, -1);       // never give the heap's top back
}

uint64_t PhysicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page_size = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page_size <= 0) return 0;
  return static_cast<uint64_t>(pages) * static_cast<uint64_t>(page_size);
}

namespace {

// The limit in bytes and where it came from: the machine's memory, or GRAIN_MEMORY_LIMIT_MB
// when that is lower (a limit above the machine's memory is held to it: the guard is never off).
double MemoryLimit(const char** source) {
  const uint64_t physical = PhysicalMemoryBytes();
  const double machine = physical > 0 ? static_cast<double>(physical) : 1e18;
  *source = "this machine's memory";
  if (const char* text = std::getenv("GRAIN_MEMORY_LIMIT_MB")) {
    char* end = nullptr;
    const double megabytes = std::strtod(text, &end);
    if (end == text || *end != '\0' || !(megabytes > 0)) {
      throw UserError(std::string("GRAIN_MEMORY_LIMIT_MB=") + text + ": must be a number of megabytes > 0");
    }
    const double bytes = megabytes * 1024 * 1024;
    if (bytes < machine) {
      *source = "the limit GRAIN_MEMORY_LIMIT_MB";
      return bytes;
    }
    *source = "this machine's memory (GRAIN_MEMORY_LIMIT_MB is above it)";
  }
  return machine;
}

}  // namespace

void CheckFitsInMemory(double bytes, const std::string& what) {
  const char* source = "";
  const double limit = MemoryLimit(&source);
  if (bytes <= limit) return;  // NaN falls through: an unknowable size is refused too
  char message[160];
  std::snprintf(message, sizeof(message), " needs %.3g GiB, more than %s (%.3g GiB)", bytes / (1u << 30), source,
                limit / (1u << 30));
  throw UserError(what + message);
}

}  // namespace grain
