#include "models/gns/baselines.h"

#include <algorithm>

#include "common/error.h"
#include "models/gns/evaluate.h"

namespace grain {

std::vector<Positionsd> AtRestSand(const Trajectory& truth, int start) {
  const int frames = static_cast<int>(truth.position.size());
  GRAIN_CHECK(start >= 0 && start < frames - 1);
  const Positionsd sand = SandOf(truth.position[start], truth.particle_type);
  return std::vector<Positionsd>(static_cast<size_t>(frames - 1 - start), sand);
}

std::vector<Positionsd> RigidSand(const Trajectory& truth, int start, const Cup& cup) {
  const int frames = static_cast<int>(truth.position.size());
  GRAIN_CHECK(start >= 0 && start < frames - 1);
  const bool has_cup =
      std::find(truth.particle_type.begin(), truth.particle_type.end(), 1) != truth.particle_type.end();
  if (!has_cup || static_cast<int>(truth.cup_pose.size()) < frames) return AtRestSand(truth, start);
  const auto pose = [&](int t) { return CupPose{truth.cup_pose[t][0], truth.cup_pose[t][1]}; };
  const Positionsd sand = SandOf(truth.position[start], truth.particle_type);
  Positionsd local(sand.rows(), 3);
  for (Eigen::Index i = 0; i < sand.rows(); ++i)
    local.row(i) = cup.ToLocal(pose(start), sand.row(i).transpose()).transpose();
  std::vector<Positionsd> out;
  for (int t = start + 1; t < frames; ++t) {
    Positionsd moved(sand.rows(), 3);
    for (Eigen::Index i = 0; i < sand.rows(); ++i)
      moved.row(i) = cup.ToWorld(pose(t), local.row(i).transpose()).transpose();
    out.push_back(std::move(moved));
  }
  return out;
}

}  // namespace grain
