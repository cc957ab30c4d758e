#include "scene/scene_config.h"

namespace grain {

bool CupConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  const auto fail = [why](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (2 * wall_thickness >= outer_diameter) {
    return fail("wall_thickness must be less than half of outer_diameter (got " + FormatNumber(wall_thickness) +
                " for a diameter of " + FormatNumber(outer_diameter) + ")");
  }
  if (wall_thickness >= height) {
    return fail("wall_thickness must be less than height (got " + FormatNumber(wall_thickness) + ")");
  }
  return true;
}

bool SceneConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  const auto fail = [why](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (cup.outer_diameter >= container.size_x || cup.outer_diameter >= container.size_y) {
    return fail("cup.outer_diameter (" + FormatNumber(cup.outer_diameter) +
                ") must be smaller than the container's inner size (" + FormatNumber(container.size_x) + " x " +
                FormatNumber(container.size_y) + ")");
  }
  const double radius = cup.outer_diameter / 2;
  if (cup.start_x - radius < 0 || cup.start_x + radius > container.size_x || cup.start_y - radius < 0 ||
      cup.start_y + radius > container.size_y) {
    return fail("the cup at rest (cup.start_x, cup.start_y) must lie over the container");
  }
  if (cup.start_z < container.size_z) {
    return fail("cup.start_z (" + FormatNumber(cup.start_z) +
                ") must be at or above the container's rim (container.size_z = " + FormatNumber(container.size_z) +
                ")");
  }
  return true;
}

}  // namespace grain
