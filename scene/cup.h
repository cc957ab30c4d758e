#pragma once
// The cup: a hollow cylinder with a bottom, open at the top, posed by u = (theta, y).
#include <Eigen/Core>

#include "common/positions.h"
#include "scene/scene_config.h"

namespace grain {

// u = (rotation about X in rad, translation along Y in m), relative to the rest pose.
struct CupPose {
  double rotation = 0;     // rad
  double translation = 0;  // m
};

// The cup's frame at one pose, for many points: a rotation and two positions.
struct PosedCup {
  Eigen::Matrix3d rotation;  // cup frame to world
  Eigen::Vector3d origin;    // m, world position of the cup frame's origin
  Eigen::Vector3d pivot;     // m, world position of the rotation pivot
  Eigen::Vector3d ToLocal(const Eigen::Vector3d& world) const { return rotation.transpose() * (world - origin); }
  Eigen::Vector3d ToWorld(const Eigen::Vector3d& local) const { return origin + rotation * local; }
  // Velocity of the cup's material at `world` when the pose moves at `rate` (per second).
  Eigen::Vector3d Velocity(const CupPose& rate, const Eigen::Vector3d& world) const {
    const Eigen::Vector3d r = world - pivot;
    // (rate.rotation, 0, 0) x r, plus the translation along Y.
    return Eigen::Vector3d(0, -rate.rotation * r.z() + rate.translation, rate.rotation * r.y());
  }
};

// The cup's rigid motion and shape. The cup frame has its origin at the centre of the
// outer bottom and its z axis along the cup's axis, pointing to the open rim.
class Cup {
 public:
  explicit Cup(const CupConfig& config);

  // World position of a cup-frame point at `pose`: rotate about the X axis through the
  // pivot, then translate along Y.
  Eigen::Vector3d ToWorld(const CupPose& pose, const Eigen::Vector3d& local) const;
  Eigen::Vector3d ToLocal(const CupPose& pose, const Eigen::Vector3d& world) const;
  // Velocity of the cup's material at `world` when the pose moves at (d theta/dt, dy/dt).
  Eigen::Vector3d Velocity(const CupPose& pose, const CupPose& rate, const Eigen::Vector3d& world) const;

  PosedCup At(const CupPose& pose) const;

  // Signed distance (m) from a cup-frame point to the cup's solid (wall and bottom):
  // negative inside the material. Exact outside the solid.
  double SignedDistanceLocal(const Eigen::Vector3d& local) const;
  // The distance and the outward unit normal of the solid (the distance's gradient), in
  // closed form.
  double SignedDistanceAndNormalLocal(const Eigen::Vector3d& local, Eigen::Vector3d* normal) const;

  // True for a cup-frame point inside the cup's cavity (below the rim, inside the wall,
  // above the bottom): where the sand starts and should stay until poured.
  bool InCavityLocal(const Eigen::Vector3d& local) const;

  // Leakage through the wall, for one particle at a cup-frame point: a particle last seen in
  // the cavity (*in_cavity) that is now outside the cup's outer envelope below the rim went
  // through the wall (a pour passes over the rim), and *leaked is set. Updates *in_cavity.
  void TrackLeak(const Eigen::Vector3d& local, char* in_cavity, char* leaked) const;

  // Particles on the mid-surfaces of the wall and the bottom, about `spacing` apart, in the
  // cup frame: the cup as the learned model sees it.
  // Throws UserError when `spacing` gives more particles than memory holds.
  Positionsd SurfaceParticles(double spacing) const;
  // How many particles SurfaceParticles(spacing) gives, counted without placing them.
  double SurfaceParticleCount(double spacing) const;

  double outer_radius() const { return outer_radius_; }
  double inner_radius() const { return inner_radius_; }
  double height() const { return height_; }
  double bottom_thickness() const { return thickness_; }
  const Eigen::Vector3d& rest_origin() const { return rest_origin_; }
  const Eigen::Vector3d& rest_pivot() const { return rest_pivot_; }

 private:
  double outer_radius_, inner_radius_, height_, thickness_;
  Eigen::Vector3d rest_origin_;  // world position of the cup frame's origin at rest
  Eigen::Vector3d rest_pivot_;   // world position of the rotation pivot at rest
};

}  // namespace grain
