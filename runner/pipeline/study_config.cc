#include "runner/pipeline/study_config.h"

#include <algorithm>
#include <cctype>
#include <cstdio>

namespace grain {

bool DatasetConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  if (4 * per_family + noise_only + no_cup == 0) {
    if (why) *why = "per_family, noise_only and no_cup are all 0: the training split would be empty";
    return false;
  }
  return true;
}

bool StudyConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  // A folder name that every shell, filesystem and report shows as it is.
  const bool plain = std::all_of(name.begin(), name.end(),
                                 [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '-' || c == '.'; });
  if (name.empty() || !plain || name == "." || name == "..") {
    std::string shown;
    for (unsigned char c : name)
      shown += std::isprint(c) ? std::string(1, static_cast<char>(c)) : "\\x" + [&] {
        char hex[3];
        std::snprintf(hex, sizeof(hex), "%02x", c);
        return std::string(hex);
      }();
    if (why) *why = "name must be a plain folder name of letters, digits, '_', '-' and '.' (got '" + shown + "')";
    return false;
  }
  // The study's folder and the files named after it (a file name holds at most 255 bytes,
  // and the report's and the batch scripts' names add to the name).
  constexpr size_t kMaxName = 128;
  if (name.size() > kMaxName) {
    if (why) {
      *why = "name is " + std::to_string(name.size()) + " characters; valid: 1 to " + std::to_string(kMaxName) +
             " (a folder and file names are made of it)";
    }
    return false;
  }
  return true;
}

}  // namespace grain
