#pragma once
// Options of the MLS-MPM sand simulator (docs/reference.md, "Ground-truth simulation").
#include <cstdint>
#include <string>

#include "common/fields.h"

namespace grain {

struct SandConfig {
  double youngs_modulus = 3.537e5;  // Pa (taichi_mpm's sand)
  double poisson_ratio = 0.3;
  double density = 400;        // kg/m^3
  double friction_angle = 20;  // degrees, Drucker-Prager; cohesion 0

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("youngs_modulus", self.youngs_modulus, "Young's modulus in Pa", Bounds::Positive());
    v.Field("poisson_ratio", self.poisson_ratio, "Poisson's ratio", Bounds::Open(-1, 0.5));
    v.Field("density", self.density, "kg/m^3", Bounds::Positive());
    v.Field("friction_angle", self.friction_angle, "Drucker-Prager friction angle in degrees", Bounds::Open(0, 90));
  }
};

struct MpmConfig {
  SandConfig sand;
  double dx = 1.0 / 128;        // m, grid spacing (paper: 128^3 over a unit cube)
  double frame_rate = 100;      // Hz, recorded frames
  int settle_frames = 100;      // frames simulated at rest first and dropped
  int frames = 300;             // H, recorded frames
  double cfl = 0.5;             // time step = cfl * dx / (elastic wave speed), unless dt > 0
  double dt = 0;                // s, fixed substep when > 0 (taichi_mpm used 1e-4)
  int particles_per_cell = 8;   // sand particles per grid cell at sampling
  double fill_height = 0.0395;  // m of sand in the cup's cavity at the start (about 1360
                                // particles at dx = 1/128, 8 per cell: the paper's 70 %)
  double jitter = 0.3;          // random offset of sampled particles, in lattice spacings
  double max_speed = 10;        // m/s; a faster particle is a numerical failure
  uint64_t seed = 1;            // sampling jitter

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("sand", self.sand, "sand material");
    v.Field("dx", self.dx, "grid spacing in m", Bounds::Positive());
    v.Field("frame_rate", self.frame_rate, "recorded frames per second", Bounds::Positive());
    v.Field("settle_frames", self.settle_frames, "frames at rest first, dropped", Bounds::AtLeast(0));
    v.Field("frames", self.frames, "recorded frames H", Bounds::AtLeast(1));
    v.Field("cfl", self.cfl, "CFL number of the automatic time step", Bounds::Open(0, 1));
    v.Field("dt", self.dt, "fixed substep in s (0 = automatic)", Bounds::AtLeast(0));
    v.Field("particles_per_cell", self.particles_per_cell, "sand particles per cell", Bounds::AtLeast(1));
    v.Field("fill_height", self.fill_height, "m of sand in the cup at the start", Bounds::Positive());
    v.Field("jitter", self.jitter, "sampling jitter in lattice spacings", Bounds::Closed(0, 0.5));
    v.Field("max_speed", self.max_speed, "m/s above which a run fails", Bounds::Positive());
    v.Field("seed", self.seed, "seed of the sampling jitter", Bounds::AtLeast(0));
  }
};

}  // namespace grain
