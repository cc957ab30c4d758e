#include "scene/cup.h"

#include <cmath>

#include <Eigen/Geometry>

#include "common/fields.h"
#include "common/memory.h"

namespace grain {
namespace {

// Signed distance to the rectangle [low_a, high_a] x [low_b, high_b] in the (a, b) plane,
// and its gradient.
double RectangleDistance(double a, double b, double low_a, double high_a, double low_b, double high_b,
                         double* grad_a = nullptr, double* grad_b = nullptr) {
  const double center_a = 0.5 * (low_a + high_a), center_b = 0.5 * (low_b + high_b);
  const double sign_a = a >= center_a ? 1 : -1, sign_b = b >= center_b ? 1 : -1;
  const double da = std::abs(a - center_a) - 0.5 * (high_a - low_a);
  const double db = std::abs(b - center_b) - 0.5 * (high_b - low_b);
  if (da > 0 || db > 0) {
    const double oa = std::max(da, 0.0), ob = std::max(db, 0.0);
    const double outside = std::hypot(oa, ob);
    if (grad_a) *grad_a = sign_a * oa / outside, *grad_b = sign_b * ob / outside;
    return outside;
  }
  if (grad_a) {
    *grad_a = da > db ? sign_a : 0;
    *grad_b = da > db ? 0 : sign_b;
  }
  return std::max(da, db);
}

Eigen::Matrix3d RotationX(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3d rotation;
  rotation << 1, 0, 0, 0, c, -s, 0, s, c;
  return rotation;
}

}  // namespace

Cup::Cup(const CupConfig& config)
    : outer_radius_(config.outer_diameter / 2),
      inner_radius_(config.outer_diameter / 2 - config.wall_thickness),
      height_(config.height),
      thickness_(config.wall_thickness),
      rest_origin_(config.start_x, config.start_y, config.start_z),
      rest_pivot_(config.start_x, config.start_y, config.start_z + config.pivot_height) {}

Eigen::Vector3d Cup::ToWorld(const CupPose& pose, const Eigen::Vector3d& local) const {
  const Eigen::Vector3d at_rest = rest_origin_ + local;
  return RotationX(pose.rotation) * (at_rest - rest_pivot_) + rest_pivot_ + Eigen::Vector3d(0, pose.translation, 0);
}

Eigen::Vector3d Cup::ToLocal(const CupPose& pose, const Eigen::Vector3d& world) const {
  const Eigen::Vector3d pivot = rest_pivot_ + Eigen::Vector3d(0, pose.translation, 0);
  const Eigen::Vector3d at_rest = RotationX(-pose.rotation) * (world - pivot) + rest_pivot_;
  return at_rest - rest_origin_;
}

Eigen::Vector3d Cup::Velocity(const CupPose& pose, const CupPose& rate, const Eigen::Vector3d& world) const {
  const Eigen::Vector3d pivot = rest_pivot_ + Eigen::Vector3d(0, pose.translation, 0);
  const Eigen::Vector3d omega(rate.rotation, 0, 0);
  return omega.cross(world - pivot) + Eigen::Vector3d(0, rate.translation, 0);
}

PosedCup Cup::At(const CupPose& pose) const {
  PosedCup posed;
  posed.rotation = RotationX(pose.rotation);
  const Eigen::Vector3d translation(0, pose.translation, 0);
  posed.pivot = rest_pivot_ + translation;
  posed.origin = posed.rotation * (rest_origin_ - rest_pivot_) + posed.pivot;
  return posed;
}

double Cup::SignedDistanceAndNormalLocal(const Eigen::Vector3d& local, Eigen::Vector3d* normal) const {
  const double rho = std::hypot(local.x(), local.y());
  double wall_a, wall_b, bottom_a, bottom_b;
  const double wall = RectangleDistance(rho, local.z(), inner_radius_, outer_radius_, 0, height_, &wall_a, &wall_b);
  const double bottom =
      RectangleDistance(rho, local.z(), -outer_radius_, outer_radius_, 0, thickness_, &bottom_a, &bottom_b);
  const double cos_phi = rho > 0 ? local.x() / rho : 1, sin_phi = rho > 0 ? local.y() / rho : 0;
  if (wall < 0 && bottom < 0) {
    // In the corner where wall and bottom overlap, the exposed faces are the outer wall,
    // the outer bottom and the cavity's corner edge (inner radius, bottom thickness).
    const double to_outer = outer_radius_ - rho, to_floor = local.z();
    const double to_edge = std::hypot(rho - inner_radius_, thickness_ - local.z());
    if (to_outer <= to_floor && to_outer <= to_edge) {
      *normal = Eigen::Vector3d(cos_phi, sin_phi, 0);
      return -to_outer;
    }
    if (to_floor <= to_edge) {
      *normal = Eigen::Vector3d(0, 0, -1);
      return -to_floor;
    }
    const double grad_rho = (inner_radius_ - rho) / to_edge, grad_z = (thickness_ - local.z()) / to_edge;
    *normal = Eigen::Vector3d(grad_rho * cos_phi, grad_rho * sin_phi, grad_z);
    return -to_edge;
  }
  const bool is_wall = wall < bottom;
  const double grad_rho = is_wall ? wall_a : bottom_a, grad_z = is_wall ? wall_b : bottom_b;
  *normal = Eigen::Vector3d(grad_rho * cos_phi, grad_rho * sin_phi, grad_z);
  return is_wall ? wall : bottom;
}

double Cup::SignedDistanceLocal(const Eigen::Vector3d& local) const {
  Eigen::Vector3d normal;
  return SignedDistanceAndNormalLocal(local, &normal);
}

bool Cup::InCavityLocal(const Eigen::Vector3d& local) const {
  return std::hypot(local.x(), local.y()) < inner_radius_ && local.z() > thickness_ && local.z() < height_;
}

void Cup::TrackLeak(const Eigen::Vector3d& local, char* in_cavity, char* leaked) const {
  const double rho = std::hypot(local.x(), local.y());
  const bool outside = rho > outer_radius_ || local.z() < 0 || local.z() >= height_;
  if (*in_cavity && outside && local.z() < height_) *leaked = 1;
  if (InCavityLocal(local)) {
    *in_cavity = 1;
  } else if (outside) {
    *in_cavity = 0;
  }
}

double Cup::SurfaceParticleCount(double spacing) const {
  // SurfaceParticles' rings counted in double (a tiny spacing would overflow its ints).
  const double wall_radius = 0.5 * (inner_radius_ + outer_radius_);
  const double bottom_z = 0.5 * thickness_;
  const double rings = std::max(1.0, std::round((height_ - bottom_z) / spacing));
  const double around = std::max(3.0, std::round(2 * M_PI * wall_radius / spacing));
  const double discs = std::max(1.0, std::round(wall_radius / spacing));
  if (!(discs < 1e6)) return (rings + 1) * around + M_PI * discs * discs;  // more than any memory holds
  double count = (rings + 1) * around + 1;
  for (int ring = 1; ring < static_cast<int>(discs); ++ring) {
    count += std::max(3.0, std::round(2 * M_PI * (wall_radius * ring / discs) / spacing));
  }
  return count;
}

Positionsd Cup::SurfaceParticles(double spacing) const {
  // Each point twice while they are gathered: in the list and in the result.
  CheckFitsInMemory(SurfaceParticleCount(spacing) * 2 * sizeof(Eigen::Vector3d),
                    "scene.cup.particle_spacing " + FormatNumber(spacing) + " m: its " +
                        FormatNumber(SurfaceParticleCount(spacing)) + " cup particles");
  std::vector<Eigen::Vector3d> points;
  const double wall_radius = 0.5 * (inner_radius_ + outer_radius_);
  const double bottom_z = 0.5 * thickness_;
  // Wall: rings from the bottom's mid-plane to the rim.
  const int rings = std::max(1, static_cast<int>(std::round((height_ - bottom_z) / spacing)));
  const int around = std::max(3, static_cast<int>(std::round(2 * M_PI * wall_radius / spacing)));
  for (int ring = 0; ring <= rings; ++ring) {
    const double z = bottom_z + (height_ - bottom_z) * ring / rings;
    const double phase = (ring % 2) * M_PI / around;  // staggered rings
    for (int k = 0; k < around; ++k) {
      const double angle = 2 * M_PI * k / around + phase;
      points.emplace_back(wall_radius * std::cos(angle), wall_radius * std::sin(angle), z);
    }
  }
  // Bottom: concentric rings inside the wall's ring.
  const int discs = std::max(1, static_cast<int>(std::round(wall_radius / spacing)));
  points.emplace_back(0, 0, bottom_z);
  for (int ring = 1; ring < discs; ++ring) {
    const double radius = wall_radius * ring / discs;
    const int count = std::max(3, static_cast<int>(std::round(2 * M_PI * radius / spacing)));
    for (int k = 0; k < count; ++k) {
      const double angle = 2 * M_PI * k / count;
      points.emplace_back(radius * std::cos(angle), radius * std::sin(angle), bottom_z);
    }
  }
  Positionsd result(static_cast<Eigen::Index>(points.size()), 3);
  for (size_t i = 0; i < points.size(); ++i) result.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
  return result;
}

}  // namespace grain
