#pragma once
// Helpers the report and the comparison share (internal to reports/).
#include <string>

#include <nlohmann/json.hpp>

#include "formats/atomic_file.h"  // ReadWholeFile, WriteFileAtomically

namespace grain {

std::string Base64(const std::string& bytes);
// Text safe inside HTML elements and attribute values.
std::string EscapeHtml(const std::string& text);

}  // namespace grain
