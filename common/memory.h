#pragma once
// Process-wide allocation policy.

namespace grain {

// Keeps freed memory in the process for reuse instead of returning it to the system: the
// GNS allocates and frees matrices of tens of MB every step, and without this each one
// comes back as fresh pages that fault on first touch (a quarter of a forward pass's time
// on this machine). Call once at the start of main.
void RetainFreedMemory();

}  // namespace grain
