#pragma once
// 3D MLS-MPM (Hu et al. 2018, "A moving least squares material point method", with APIC
// transfers and quadratic B-splines) for Drucker-Prager sand poured from a kinematic cup
// into a container: the ground truth the learned model trains on.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/job_status.h"
#include "common/positions.h"
#include "models/mpm/material.h"
#include "models/mpm/mpm_config.h"
#include "scene/cup.h"
#include "scene/scene_config.h"
#include "scene/trajectory.h"

namespace grain {

// Raised whenever a change to the simulator changes its results, so that stored
// simulations of an older simulator are not taken for new ones.
constexpr int kSimulatorVersion = 1;

// What the sand collides with.
struct MpmScene {
  SceneConfig scene;
  bool cup_present = true;        // false: the sand falls with no cup (a training case)
  bool container_present = true;  // false: only the floor z = 0 and the domain's edges
};

// Changes every substep (CONTRIBUTING.md, habit 1): particles and the grid's scratch arrays.
struct MpmState {
  Positionsd x;                         // [N,3] m
  Positionsd v;                         // [N,3] m/s
  std::vector<Eigen::Matrix3d> C;       // [N] APIC affine velocity, 1/s
  std::vector<Eigen::Matrix3d> F;       // [N] elastic deformation gradient
  std::vector<Eigen::Matrix3d> stress;  // [N] Kirchhoff stress of F, Pa
  std::vector<Eigen::Matrix3d> V;       // [N] right singular vectors of F (SVD warm start)
  Eigen::VectorXd log_volume_gain;      // [N] volume correction (Tampubolon et al. 2017)
  std::vector<char> in_cavity;          // [N] inside the cup's cavity after the last substep
  std::vector<char> leaked;             // [N] crossed the cup wall below the rim
  std::vector<char> held;               // [N] reached the domain's edge and was held there
  double particle_volume = 0;           // m^3, at rest
  double particle_mass = 0;             // kg
  double time = 0;                      // s
  // Grid scratch, sized to the simulation domain; only active nodes are touched.
  std::vector<double> grid_mass;
  std::vector<Eigen::Vector3d> grid_velocity;
  std::vector<int> active;  // nodes with mass this substep
};

struct MpmTimings {
  double p2g = 0, grid = 0, g2p = 0, collider = 0;  // s, summed over substeps
};

struct MpmRun {
  JobStatus status = JobStatus::kOk;
  std::string reason;            // why it failed
  std::vector<Positionsd> sand;  // [H] sand positions per recorded frame
  std::vector<CupPose> poses;    // [H] cup pose per recorded frame
  int particles = 0;
  int leaked = 0;               // sand particles that crossed the cup wall below its rim
  int held_at_domain_edge = 0;  // sand particles flung to the domain's edge and held
  int substeps_per_frame = 0;
  double dt = 0;  // s
  long long particle_substeps = 0;
  MpmTimings timings;
  double seconds = 0;  // wall time of the run
};

class MpmSimulator {
 public:
  // Requires: config and scene valid (throws UserError otherwise).
  MpmSimulator(const MpmConfig& config, const MpmScene& scene);

  // Sand on a jittered lattice in the cup's cavity up to config.fill_height (with no cup,
  // in the same place), at rest, in world coordinates.
  Positionsd SampleSand() const;
  // About how many particles SampleSand gives, without sampling (sizes are checked first).
  double SandCountEstimate() const;
  // The memory a run's sand needs (state and recorded frames), from that estimate.
  double SandBytesEstimate() const;
  // A state at rest for `positions`, each particle holding `volume` m^3 (default: the
  // lattice volume (dx^3 / particles_per_cell)).
  MpmState MakeState(const Positionsd& positions, double volume = 0) const;

  // One substep of length dt() with the cup at `pose` moving at `rate` (per second).
  // Returns "" or the reason of a numerical failure (NaN, a particle faster than
  // max_speed, a particle through the floor).
  std::string Substep(const CupPose& pose, const CupPose& rate, MpmState* state, MpmTimings* timings) const;

  // Settles at rest for settle_frames, then follows the trajectory for H frames,
  // recording each frame. A numerical failure ends the run with status "failed".
  MpmRun Run(const CupTrajectory& trajectory) const;

  double dt() const { return dt_; }
  int substeps_per_frame() const { return substeps_; }
  const Cup& cup() const { return cup_; }
  Eigen::Vector3d domain_upper() const { return lower_ + dx_ * (size_.cast<double>() - Eigen::Vector3d::Ones()); }
  const MpmScene& scene() const { return scene_; }

 private:
  int NodeIndex(int i, int j, int k) const { return (i * size_.y() + j) * size_.z() + k; }
  void ParticlesToGrid(MpmState* state) const;
  void UpdateGrid(const CupPose& pose, const CupPose& rate, MpmState* state) const;
  void GridToParticles(MpmState* state) const;
  std::string CollideParticles(const CupPose& pose, const CupPose& rate, const Positionsd& previous,
                               MpmState* state) const;
  void CollideNode(const Eigen::Vector3d& position, const PosedCup& posed, const CupPose& rate,
                   Eigen::Vector3d* velocity) const;

  MpmConfig config_;
  MpmScene scene_;
  SandMaterial material_;
  Cup cup_;
  double dx_, dt_;
  int substeps_;
  Eigen::Vector3d lower_;  // m, world position of node (0, 0, 0)
  Eigen::Vector3i size_;   // nodes per axis
};

}  // namespace grain
