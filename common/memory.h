#pragma once
// Process-wide allocation policy, and the memory a size read from a file or a config may ask for.
#include <cstdint>
#include <string>

namespace grain {

// Keeps freed memory in the process for reuse instead of returning it to the system: the
// GNS allocates and frees matrices of tens of MB every step, and without this each one
// comes back as fresh pages that fault on first touch (a quarter of a forward pass's time
// on this machine). Call once at the start of main.
void RetainFreedMemory();

// This machine's physical memory in bytes (sysconf), or 0 when it cannot be told.
uint64_t PhysicalMemoryBytes();

// Throws UserError("<what> needs X GiB, more than this machine's Y GiB ...") when `bytes`
// is more than the physical memory: sizes that come from a file or a config are checked
// before anything is allocated, so a typo is an error instead of an hour of swapping or a
// crash. The limit may be lowered with the environment variable GRAIN_MEMORY_LIMIT_MB (a
// value above the physical memory is held to it).
void CheckFitsInMemory(double bytes, const std::string& what);

}  // namespace grain
