#pragma once
// The pouring world (paper Sec. IV-A): an open-top container, a cup above it that rotates
// about X and translates along Y, sand inside the cup. SI units, z up; the container's
// inner floor is the plane z = 0 and its inner walls are x = 0, x = size_x, y = 0,
// y = size_y.
#include <string>

#include "common/fields.h"

namespace grain {

struct ContainerConfig {
  double size_x = 0.10;   // m, inner width
  double size_y = 0.20;   // m, inner length (the pouring direction)
  double size_z = 0.20;   // m, inner height of the walls
  double friction = 0.2;  // Coulomb friction of walls and floor with sand

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("size_x", self.size_x, "inner width in m", Bounds::Positive());
    v.Field("size_y", self.size_y, "inner length in m (pouring direction)", Bounds::Positive());
    v.Field("size_z", self.size_z, "inner wall height in m", Bounds::Positive());
    v.Field("friction", self.friction, "Coulomb friction of walls and floor", Bounds::AtLeast(0));
  }
};

struct CupConfig {
  double outer_diameter = 0.07;      // m (paper: a 7 x 10 cm glass)
  double height = 0.10;              // m, outer height, bottom to rim
  double wall_thickness = 0.008;     // m, wall and bottom; at least two grid cells of the
                                     // simulator so that no sand crosses it
  double start_x = 0.05;             // m, cup axis at rest (default: over the container's middle)
  double start_y = 0.10;             // m
  double start_z = 0.21;             // m, outer bottom at rest (1 cm above the container's rim)
  double pivot_height = 0.10;        // m above the outer bottom on the axis; default the rim's
                                     // centre
  double friction = 0.2;             // Coulomb friction with sand (taichi_mpm "slip with
                                     // friction 0.2")
  double particle_spacing = 0.0062;  // m, spacing of the cup's particles for the learned
                                     // model (one layer on the wall and bottom mid-surfaces)

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("outer_diameter", self.outer_diameter, "outer diameter in m", Bounds::Positive());
    v.Field("height", self.height, "outer height in m", Bounds::Positive());
    v.Field("wall_thickness", self.wall_thickness, "wall and bottom thickness in m", Bounds::Positive());
    v.Field("start_x", self.start_x, "cup axis x at rest, m", Bounds::Any());
    v.Field("start_y", self.start_y, "cup axis y at rest, m", Bounds::Any());
    v.Field("start_z", self.start_z, "outer bottom z at rest, m", Bounds::Any());
    v.Field("pivot_height", self.pivot_height, "rotation pivot above the outer bottom, m", Bounds::Any());
    v.Field("friction", self.friction, "Coulomb friction with sand", Bounds::AtLeast(0));
    v.Field("particle_spacing", self.particle_spacing, "spacing of the cup's particles, m", Bounds::Positive());
  }
};

// Limits on the cup pose u = (rotation about X, translation along Y) relative to rest.
struct PoseLimits {
  double max_rotation = 2.8973;         // rad, |theta| bound
  double max_translation = 0.1;         // m, |y| bound
  double max_rotation_rate = 0.05;      // rad per frame (5 rad/s at 100 Hz)
  double max_translation_rate = 0.002;  // m per frame (0.2 m/s at 100 Hz)

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("max_rotation", self.max_rotation, "rad, bound on |rotation|", Bounds::Positive());
    v.Field("max_translation", self.max_translation, "m, bound on |translation|", Bounds::Positive());
    v.Field("max_rotation_rate", self.max_rotation_rate, "rad per frame", Bounds::Positive());
    v.Field("max_translation_rate", self.max_translation_rate, "m per frame", Bounds::Positive());
  }
};

struct SceneConfig {
  ContainerConfig container;
  CupConfig cup;
  PoseLimits limits;

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("container", self.container, "open-top container");
    v.Section("cup", self.cup, "the pouring cup");
    v.Section("limits", self.limits, "cup pose bounds and rate limits");
  }
};

}  // namespace grain
