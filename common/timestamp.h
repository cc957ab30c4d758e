#pragma once
// The one wall-clock stamp grain writes into logs and records: UTC, ISO 8601, to the second.
#include <string>

namespace grain {

// "2026-12-20T03:49:06Z"
std::string UtcTimestamp();

}  // namespace grain
