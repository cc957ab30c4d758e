#include "runner/study_config.h"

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
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") {
    if (why) *why = "name must be a plain folder name (got '" + name + "')";
    return false;
  }
  return true;
}

}  // namespace grain
