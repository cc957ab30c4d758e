#include "models/mpm/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "common/error.h"
#include "common/fields.h"
#include "common/memory.h"

namespace grain {
namespace {

constexpr double kGravity = 9.81;  // m/s^2, along -z

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Removes the part of `relative` moving into a surface of outward normal `normal` and
// applies Coulomb friction, in proportion to the removed speed, to the tangential part.
// Motion away from the surface is kept.
Eigen::Vector3d SeparateWithFriction(const Eigen::Vector3d& relative, const Eigen::Vector3d& normal, double friction) {
  const double normal_speed = relative.dot(normal);
  if (normal_speed >= 0) return relative;
  const Eigen::Vector3d tangential = relative - normal_speed * normal;
  const double tangential_speed = tangential.norm();
  const double lost = -normal_speed;
  if (tangential_speed <= friction * lost) return Eigen::Vector3d::Zero();
  return tangential * (1 - friction * lost / tangential_speed);
}

// Quadratic B-spline weights and base node of a particle (Hu et al. 2018).
struct Stencil {
  Eigen::Vector3i base;
  Eigen::Vector3d fx;  // position in cells relative to base
  double w[3][3];      // [axis][offset]
};

inline Stencil MakeStencil(const Eigen::Vector3d& x, const Eigen::Vector3d& lower, double inv_dx) {
  Stencil s;
  const Eigen::Vector3d cell = (x - lower) * inv_dx;
  for (int d = 0; d < 3; ++d) {
    s.base(d) = static_cast<int>(std::floor(cell(d) - 0.5));
    const double f = cell(d) - s.base(d);
    s.fx(d) = f;
    s.w[d][0] = 0.5 * (1.5 - f) * (1.5 - f);
    s.w[d][1] = 0.75 - (f - 1) * (f - 1);
    s.w[d][2] = 0.5 * (f - 0.5) * (f - 0.5);
  }
  return s;
}

}  // namespace

MpmSimulator::MpmSimulator(const MpmConfig& config, const MpmScene& scene)
    : config_(config), scene_(scene), material_(config.sand), cup_(scene.scene.cup), dx_(config.dx) {
  std::string why;
  if (!config.IsValid(&why)) throw UserError("simulator: " + why);
  if (!scene.scene.IsValid(&why)) throw UserError("scene: " + why);
  const double frame = 1.0 / config.frame_rate;
  const double stable = config.cfl * dx_ / material_.WaveSpeed();
  const double wanted = config.dt > 0 ? config.dt : stable;
  // Counted in double: a substep of 1e-300 s would overflow an int to a negative count (and
  // become one substep of a whole frame). More substeps than this are a typo, not a study.
  constexpr double kMaxSubstepsPerFrame = 1e5;
  const double substeps = std::ceil(frame / wanted - 1e-9);
  if (!(substeps <= kMaxSubstepsPerFrame)) {
    // Both keys the count follows from: a frame of 1/frame_rate s in substeps of dt (or of
    // dx's stable substep).
    throw UserError("simulator.frame_rate " + FormatNumber(config.frame_rate) + " (a frame of " + FormatNumber(frame) +
                    " s) in substeps of " +
                    (config.dt > 0
                         ? "simulator.dt " + FormatNumber(config.dt) + " s"
                         : "simulator.dx " + FormatNumber(dx_) + " m's stable " + FormatNumber(stable) + " s") +
                    " needs " + FormatNumber(substeps) + " substeps per frame; at most " +
                    std::to_string(static_cast<int>(kMaxSubstepsPerFrame)) + " (raise frame_rate, dt or dx)");
  }
  substeps_ = std::max(1, static_cast<int>(substeps));
  dt_ = frame / substeps_;

  // The domain: the container and everywhere the cup can reach, plus a margin.
  const SceneConfig& s = scene.scene;
  const double radius = s.cup.outer_diameter / 2;
  // The cup's farthest point from its pivot: a corner of the bottom or of the rim.
  const double reach =
      std::hypot(radius, std::max(std::abs(s.cup.pivot_height), std::abs(s.cup.height - s.cup.pivot_height)));
  const Eigen::Vector3d pivot = cup_.rest_pivot();
  const double margin = 4 * dx_;
  const double spill = 0.06;  // m, room beyond the cup's reach for sand poured off its rim
  Eigen::Vector3d low(std::min(0.0, s.cup.start_x - radius),
                      std::min(0.0, pivot.y() - s.limits.max_translation - reach - spill), 0.0);
  Eigen::Vector3d high(std::max(s.container.size_x, s.cup.start_x + radius),
                       std::max(s.container.size_y, pivot.y() + s.limits.max_translation + reach + spill),
                       std::max(s.container.size_z, pivot.z() + reach + spill));
  low -= Eigen::Vector3d::Constant(margin);
  high += Eigen::Vector3d::Constant(margin);
  lower_ = low;
  // The grid's size in double first: a tiny dx (with a dt that makes its substeps few)
  // would overflow the int extents, or ask for more memory than there is.
  const Eigen::Array3d extent = ((high - low) / dx_).array().ceil() + 1;
  constexpr double kBytesPerNode = sizeof(double) + sizeof(Eigen::Vector3d) + sizeof(int);
  CheckFitsInMemory(extent.prod() * kBytesPerNode,
                    "simulator.dx " + FormatNumber(dx_) + " m: its grid of " + FormatNumber(extent.prod()) + " nodes");
  size_ = extent.cast<int>();
}

double MpmSimulator::SandCountEstimate() const {
  // The sampled cylinder's volume over each particle's share (SampleSand's lattice).
  const double spacing = dx_ / std::cbrt(static_cast<double>(config_.particles_per_cell));
  const double radius = cup_.inner_radius();
  return M_PI * radius * radius * config_.fill_height / (spacing * spacing * spacing);
}

double MpmSimulator::SandBytesEstimate() const {
  // Per particle: its state (x, v, C, F, stress, V) and a recorded position per frame.
  return SandCountEstimate() * (2 * 3 * 8 + 4 * 9 * 8 + 3 * 8.0 * config_.frames);
}

Positionsd MpmSimulator::SampleSand() const {
  CheckFitsInMemory(SandBytesEstimate(), "simulator: about " + FormatNumber(std::round(SandCountEstimate())) +
                                             " sand particles (simulator.dx " + FormatNumber(dx_) +
                                             " m, simulator.particles_per_cell " +
                                             std::to_string(config_.particles_per_cell) + ", simulator.fill_height " +
                                             FormatNumber(config_.fill_height) + " m) over " +
                                             std::to_string(config_.frames) + " simulator.frames");
  const double spacing = dx_ / std::cbrt(static_cast<double>(config_.particles_per_cell));
  const double radius = cup_.inner_radius() - 0.5 * spacing;
  const double bottom = cup_.bottom_thickness() + 0.5 * spacing;
  const double top = cup_.bottom_thickness() + config_.fill_height;
  std::mt19937_64 generator(config_.seed);
  std::uniform_real_distribution<double> jitter(-config_.jitter * spacing, config_.jitter * spacing);
  std::vector<Eigen::Vector3d> points;
  const int across = static_cast<int>(std::floor(radius / spacing));
  for (double z = bottom; z <= top - 0.5 * spacing + 1e-12; z += spacing) {
    for (int i = -across; i <= across; ++i) {
      for (int j = -across; j <= across; ++j) {
        const double x = i * spacing, y = j * spacing;
        if (std::hypot(x, y) > radius) continue;
        Eigen::Vector3d local(x + jitter(generator), y + jitter(generator), z + jitter(generator));
        local.z() = std::max(local.z(), cup_.bottom_thickness() + 1e-4);
        if (std::hypot(local.x(), local.y()) > cup_.inner_radius() - 1e-4) {
          local.head<2>() *= (cup_.inner_radius() - 1e-4) / std::hypot(local.x(), local.y());
        }
        points.push_back(cup_.ToWorld({}, local));
      }
    }
  }
  Positionsd positions(static_cast<Eigen::Index>(points.size()), 3);
  for (size_t p = 0; p < points.size(); ++p) positions.row(static_cast<Eigen::Index>(p)) = points[p].transpose();
  return positions;
}

MpmState MpmSimulator::MakeState(const Positionsd& positions, double volume) const {
  MpmState state;
  const Eigen::Index n = positions.rows();
  state.x = positions;
  state.v = Positionsd::Zero(n, 3);
  state.C.assign(n, Eigen::Matrix3d::Zero());
  state.F.assign(n, Eigen::Matrix3d::Identity());
  state.stress.assign(n, Eigen::Matrix3d::Zero());
  state.V.assign(n, Eigen::Matrix3d::Identity());
  state.log_volume_gain = Eigen::VectorXd::Zero(n);
  state.in_cavity.assign(n, 0);
  state.leaked.assign(n, 0);
  state.held.assign(n, 0);
  for (Eigen::Index p = 0; p < n; ++p) {
    state.in_cavity[p] = scene_.cup_present && cup_.InCavityLocal(cup_.ToLocal({}, positions.row(p).transpose()));
  }
  state.particle_volume = volume > 0 ? volume : dx_ * dx_ * dx_ / config_.particles_per_cell;
  state.particle_mass = material_.density * state.particle_volume;
  const size_t nodes = static_cast<size_t>(size_.prod());
  state.grid_mass.assign(nodes, 0.0);
  state.grid_velocity.assign(nodes, Eigen::Vector3d::Zero());
  state.active.reserve(nodes / 8);
  return state;
}

void MpmSimulator::ParticlesToGrid(MpmState* state) const {
  const double inv_dx = 1 / dx_;
  const double mass = state->particle_mass;
  // MLS-MPM's stress term: -dt V0 (4 / dx^2) tau, merged with the APIC term m C.
  const double stress_scale = -dt_ * state->particle_volume * 4 * inv_dx * inv_dx;
  for (Eigen::Index p = 0; p < state->x.rows(); ++p) {
    const Stencil s = MakeStencil(state->x.row(p).transpose(), lower_, inv_dx);
    // Each node receives w (m v + A (x_i - x_p)) with A the stress and APIC term; with
    // x_i - x_p = ((a, b, c) - fx) dx that is m v - A fx dx plus a, b, c times A's columns dx.
    const Eigen::Matrix3d affine = (stress_scale * state->stress[p] + mass * state->C[p]) * dx_;
    const Eigen::Vector3d origin = mass * state->v.row(p).transpose() - affine * s.fx;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) {
        const double wab = s.w[0][a] * s.w[1][b];
        const int row = NodeIndex(s.base.x() + a, s.base.y() + b, 0);
        const Eigen::Vector3d line = origin + a * affine.col(0) + b * affine.col(1);
        for (int c = 0; c < 3; ++c) {
          const double weight = wab * s.w[2][c];
          if (weight == 0) continue;  // a particle half a cell from a node: no share
          const int node = row + s.base.z() + c;
          if (state->grid_mass[node] == 0) state->active.push_back(node);
          state->grid_mass[node] += weight * mass;
          state->grid_velocity[node] += weight * (line + c * affine.col(2));
        }
      }
    }
  }
}

void MpmSimulator::CollideNode(const Eigen::Vector3d& position, const PosedCup& posed, const CupPose& rate,
                               Eigen::Vector3d* velocity) const {
  const ContainerConfig& box = scene_.scene.container;
  const double band = dx_;
  // The floor z = 0 under the whole domain.
  if (position.z() < band) {
    *velocity = SeparateWithFriction(*velocity, Eigen::Vector3d::UnitZ(), box.friction);
  }
  if (scene_.container_present && position.z() < box.size_z) {
    // Thin walls: a node near a wall is pushed back to its own side.
    const auto wall = [&](double coordinate, double plane, int axis, bool within, double inward) {
      const double distance = coordinate - plane;
      if (!within || std::abs(distance) >= band) return;
      // The node's side of the wall; a node on the plane belongs to the container's inside.
      Eigen::Vector3d normal = Eigen::Vector3d::Zero();
      normal(axis) = distance * inward >= 0 ? inward : -inward;
      *velocity = SeparateWithFriction(*velocity, normal, box.friction);
    };
    const bool within_y = position.y() > -band && position.y() < box.size_y + band;
    const bool within_x = position.x() > -band && position.x() < box.size_x + band;
    wall(position.x(), 0, 0, within_y, 1);
    wall(position.x(), box.size_x, 0, within_y, -1);
    wall(position.y(), 0, 1, within_x, 1);
    wall(position.y(), box.size_y, 1, within_x, -1);
  }
  if (scene_.cup_present) {
    Eigen::Vector3d normal_local;
    const double distance = cup_.SignedDistanceAndNormalLocal(posed.ToLocal(position), &normal_local);
    if (distance < band) {
      const Eigen::Vector3d cup_velocity = posed.Velocity(rate, position);
      *velocity = cup_velocity + SeparateWithFriction(*velocity - cup_velocity, posed.rotation * normal_local,
                                                      scene_.scene.cup.friction);
    }
  }
}

void MpmSimulator::UpdateGrid(const CupPose& pose, const CupPose& rate, MpmState* state) const {
  const PosedCup posed = cup_.At(pose);
  for (int node : state->active) {
    Eigen::Vector3d& velocity = state->grid_velocity[node];
    velocity /= state->grid_mass[node];
    velocity.z() -= dt_ * kGravity;
    const int k = node % size_.z(), j = (node / size_.z()) % size_.y(), i = node / (size_.y() * size_.z());
    // The domain's edges are sticky.
    if (i < 2 || j < 2 || k < 2 || i >= size_.x() - 2 || j >= size_.y() - 2 || k >= size_.z() - 2) {
      velocity.setZero();
      continue;
    }
    CollideNode(lower_ + dx_ * Eigen::Vector3d(i, j, k), posed, rate, &velocity);
  }
}

void MpmSimulator::GridToParticles(MpmState* state) const {
  const double inv_dx = 1 / dx_;
  for (Eigen::Index p = 0; p < state->x.rows(); ++p) {
    const Stencil s = MakeStencil(state->x.row(p).transpose(), lower_, inv_dx);
    // v = sum w v_i and C = (4 / dx^2) sum w v_i (x_i - x_p)^T. With x_i - x_p =
    // ((a, b, c) - fx) dx, C = (4 / dx) ([sum w v_i a, sum w v_i b, sum w v_i c] - v fx^T):
    // three weighted sums instead of an outer product per node.
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
    Eigen::Vector3d by_a = Eigen::Vector3d::Zero(), by_b = Eigen::Vector3d::Zero(), by_c = Eigen::Vector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d sum_a = Eigen::Vector3d::Zero();
      for (int b = 0; b < 3; ++b) {
        const double wab = s.w[0][a] * s.w[1][b];
        const Eigen::Vector3d* node = &state->grid_velocity[NodeIndex(s.base.x() + a, s.base.y() + b, s.base.z())];
        const Eigen::Vector3d w0 = (wab * s.w[2][0]) * node[0];
        const Eigen::Vector3d w1 = (wab * s.w[2][1]) * node[1];
        const Eigen::Vector3d w2 = (wab * s.w[2][2]) * node[2];
        const Eigen::Vector3d sum_b = w0 + w1 + w2;
        by_c += w1 + 2 * w2;
        by_b += b * sum_b;
        sum_a += sum_b;
      }
      by_a += a * sum_a;
      velocity += sum_a;
    }
    Eigen::Matrix3d affine;
    affine.col(0) = by_a - velocity * s.fx.x();
    affine.col(1) = by_b - velocity * s.fx.y();
    affine.col(2) = by_c - velocity * s.fx.z();
    affine *= 4 * inv_dx;
    state->v.row(p) = velocity.transpose();
    state->C[p] = affine;
    state->x.row(p) += dt_ * velocity.transpose();
    state->F[p] = (Eigen::Matrix3d::Identity() + dt_ * affine) * state->F[p];
    state->stress[p] = ProjectAndStress(material_, &state->F[p], &state->log_volume_gain(p), &state->V[p]);
  }
}

std::string MpmSimulator::CollideParticles(const CupPose& pose, const CupPose& rate, const Positionsd& previous,
                                           MpmState* state) const {
  const ContainerConfig& box = scene_.scene.container;
  const Eigen::Vector3d upper = domain_upper();
  const PosedCup posed = cup_.At(pose);
  for (Eigen::Index p = 0; p < state->x.rows(); ++p) {
    Eigen::Vector3d x = state->x.row(p).transpose();
    Eigen::Vector3d v = state->v.row(p).transpose();
    if (!x.allFinite() || !v.allFinite()) return "particle " + std::to_string(p) + " has a NaN position or velocity";
    if (v.norm() > config_.max_speed) {
      return "particle " + std::to_string(p) + " moves at " + FormatNumber(v.norm()) + " m/s, above max_speed " +
             FormatNumber(config_.max_speed);
    }
    if (x.z() < -dx_) return "particle " + std::to_string(p) + " went through the floor";
    // Floor and container walls: a particle stays on the side it came from.
    if (x.z() < 0) x.z() = 0, v.z() = std::max(v.z(), 0.0);
    if (scene_.container_present && x.z() < box.size_z) {
      const Eigen::Vector3d before = previous.row(p).transpose();
      for (int axis = 0; axis < 2; ++axis) {
        const double extent = axis == 0 ? box.size_x : box.size_y;
        const int other = 1 - axis;
        const double other_extent = axis == 0 ? box.size_y : box.size_x;
        // Outside the wall's span both before and after: the move did not meet this wall.
        const bool before_within = before(other) >= 0 && before(other) <= other_extent;
        const bool after_within = x(other) >= 0 && x(other) <= other_extent;
        if (!before_within && !after_within) continue;
        for (double plane : {0.0, extent}) {
          if ((before(axis) >= plane) != (x(axis) >= plane)) {
            const double side = before(axis) >= plane ? 1 : -1;
            x(axis) = plane + side * 1e-6;
            v(axis) = 0;
          }
        }
      }
    }
    if (scene_.cup_present) {
      // Out of the cup's material, to the side it came from: a substep moves a particle far
      // less than half the wall, so the nearest surface is that side.
      Eigen::Vector3d local = posed.ToLocal(x);
      Eigen::Vector3d normal_local;
      const double distance = cup_.SignedDistanceAndNormalLocal(local, &normal_local);
      if (distance < 0) {
        local += (-distance + 1e-7) * normal_local;
        x = posed.ToWorld(local);
        const Eigen::Vector3d cup_velocity = posed.Velocity(rate, x);
        v = cup_velocity +
            SeparateWithFriction(v - cup_velocity, posed.rotation * normal_local, scene_.scene.cup.friction);
      }
      cup_.TrackLeak(local, &state->in_cavity[p], &state->leaked[p]);
    }
    // The domain's edges are sticky: a particle flung that far stops there.
    for (int d = 0; d < 3; ++d) {
      const double low = lower_(d) + 2 * dx_, high = upper(d) - 2 * dx_;
      if (x(d) < low || x(d) > high) {
        x(d) = std::clamp(x(d), low, high);
        v.setZero();
        state->C[p].setZero();
        if (!state->held[p]) state->held[p] = 1;
      }
    }
    state->x.row(p) = x.transpose();
    state->v.row(p) = v.transpose();
  }
  return "";
}

std::string MpmSimulator::Substep(const CupPose& pose, const CupPose& rate, MpmState* state,
                                  MpmTimings* timings) const {
  auto start = Clock::now();
  for (int node : state->active) {
    state->grid_mass[node] = 0;
    state->grid_velocity[node].setZero();
  }
  state->active.clear();
  ParticlesToGrid(state);
  timings->p2g += Since(start);
  start = Clock::now();
  UpdateGrid(pose, rate, state);
  timings->grid += Since(start);
  start = Clock::now();
  const Positionsd previous = state->x;
  GridToParticles(state);
  timings->g2p += Since(start);
  start = Clock::now();
  const std::string failure = CollideParticles(pose, rate, previous, state);
  timings->collider += Since(start);
  state->time += dt_;
  return failure;
}

MpmRun MpmSimulator::Run(const CupTrajectory& trajectory) const {
  const auto start = Clock::now();
  MpmRun run;
  MpmState state = MakeState(SampleSand());
  run.particles = static_cast<int>(state.x.rows());
  run.substeps_per_frame = substeps_;
  run.dt = dt_;
  const int settle = config_.settle_frames;
  const int frames = config_.frames;
  const auto pose_at = [&](int frame) {
    if (frame < settle || trajectory.poses.empty()) return CupPose{};
    const size_t index = std::min(static_cast<size_t>(frame - settle), trajectory.poses.size() - 1);
    return trajectory.poses[index];
  };
  for (int frame = 0; frame < settle + frames; ++frame) {
    if (frame >= settle) {
      run.sand.push_back(state.x);
      run.poses.push_back(pose_at(frame));
    }
    if (frame == settle + frames - 1) break;
    const CupPose from = pose_at(frame), to = pose_at(frame + 1);
    const CupPose rate{(to.rotation - from.rotation) * config_.frame_rate,
                       (to.translation - from.translation) * config_.frame_rate};
    for (int step = 1; step <= substeps_; ++step) {
      const double alpha = static_cast<double>(step) / substeps_;
      const CupPose pose{from.rotation + alpha * (to.rotation - from.rotation),
                         from.translation + alpha * (to.translation - from.translation)};
      const std::string failure = Substep(pose, rate, &state, &run.timings);
      run.particle_substeps += state.x.rows();
      if (!failure.empty()) {
        run.status = JobStatus::kFailed;
        run.reason = "frame " + std::to_string(frame) + ": " + failure;
        run.leaked = static_cast<int>(std::count(state.leaked.begin(), state.leaked.end(), 1));
        run.held_at_domain_edge = static_cast<int>(std::count(state.held.begin(), state.held.end(), 1));
        run.seconds = Since(start);
        return run;
      }
    }
  }
  run.leaked = static_cast<int>(std::count(state.leaked.begin(), state.leaked.end(), 1));
  run.held_at_domain_edge = static_cast<int>(std::count(state.held.begin(), state.held.end(), 1));
  run.seconds = Since(start);
  return run;
}

}  // namespace grain
