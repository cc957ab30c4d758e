#include "common/fields.h"

#include <algorithm>
#include <charconv>

namespace grain {

bool Bounds::Contains(double value) const {
  if (!std::isfinite(value)) return false;  // configs hold finite numbers only
  if (!choices.empty()) {
    return std::find(choices.begin(), choices.end(), value) != choices.end();
  }
  if (min_open ? !(value > min) : !(value >= min)) return false;
  if (max_open ? !(value < max) : !(value <= max)) return false;
  return true;
}

std::string Bounds::Describe() const {
  if (!choices.empty()) {
    std::string text = "one of";
    for (size_t i = 0; i < choices.size(); ++i) {
      text += i == 0 ? " " : ", ";
      text += FormatNumber(choices[i]);
    }
    return text;
  }
  const bool has_min = std::isfinite(min);
  const bool has_max = std::isfinite(max);
  if (has_min && has_max) {
    return std::string("in ") + (min_open ? "(" : "[") + FormatNumber(min) + ", " + FormatNumber(max) +
           (max_open ? ")" : "]");
  }
  if (has_min) return std::string(min_open ? "> " : ">= ") + FormatNumber(min);
  if (has_max) return std::string(max_open ? "< " : "<= ") + FormatNumber(max);
  return "a finite number";
}

std::string FormatNumber(double value) {
  char buffer[64];
  auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace grain
