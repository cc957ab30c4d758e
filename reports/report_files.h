#pragma once
// Helpers the report and the comparison share (internal to reports/).
#include <string>

#include <nlohmann/json.hpp>

namespace grain {

std::string ReadWholeFile(const std::string& path);  // "" when it cannot be read
// The JSON of `path`, or null when it is missing or malformed.
nlohmann::ordered_json ReadJsonOrNull(const std::string& path);
std::string Base64(const std::string& bytes);
// Text safe inside HTML elements and attribute values.
std::string EscapeHtml(const std::string& text);
// Writes `text` whole or not at all (formats/atomic_file.h); throws UserError naming `path`.
void WriteHtml(const std::string& path, const std::string& text);

}  // namespace grain
