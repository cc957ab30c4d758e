#include "planning/dynamics.h"

#include <algorithm>
#include <stdexcept>

#include "common/error.h"
#include "models/gns/evaluate.h"
#include "models/gns/pose_adjoint.h"

namespace grain {

Positionsd Dynamics::FinalSandAndGradient(const std::vector<CupPose>&,
                                          const std::function<Positionsd(const Positionsd&)>&,
                                          std::vector<CupPose>*) const {
  throw std::logic_error("the " + Name() + " dynamics has no gradient");
}

namespace {

// The GNS along the plan's poses: Rollout in float (the stored plans' arithmetic), the
// adjoint's forward and backward sweeps for a gradient; in double for the gradient checks.
class GnsDynamics : public Dynamics {
 public:
  GnsDynamics(const LearnedSimulator& model, const Positionsf& start, const std::vector<int>& particle_type,
              const CupConfig& cup_config, const GnsArithmetic& arithmetic)
      : model_(model), placement_(start, particle_type, cup_config), arithmetic_(arithmetic) {
    if (arithmetic_.in_double) network_double_ = model_.network.Cast<double>();
    if (!arithmetic_.in_double && model_.precision == Precision::kBf16)
      pack_ = std::make_shared<NetworkPack>(PackNetwork(model_.network, true));
  }

  Positionsd FinalSand(const std::vector<CupPose>& poses) const override {
    const int C = model_.features.C;
    GRAIN_CHECK(static_cast<int>(poses.size()) > C + 1);
    PoseRolloutOptions options;
    options.graphs = arithmetic_.graphs;
    if (arithmetic_.in_double) {
      const Positionsd last =
          RolloutAlongPoses<double>(model_, network_double_, placement_, poses, {}, nullptr, options);
      return last.rows() == 0 ? Positionsd(0, 3) : Sand(last);
    }
    if (arithmetic_.graphs != nullptr) {
      const Positionsf last =
          RolloutAlongPoses<float>(model_, model_.network, placement_, poses, {}, nullptr, options, pack_.get());
      return last.rows() == 0 ? Positionsd(0, 3) : Sand(last);
    }
    // Frames of the cup's particles along the poses; the sand rows of frames after C are
    // predicted by the rollout (their values here are not read).
    std::vector<Positionsf> frames;
    frames.reserve(poses.size());
    for (const CupPose& pose : poses) frames.push_back(placement_.Frame(pose));
    const std::vector<Positionsf> rollout = Rollout(model_, frames, placement_.particle_type(), poses);
    if (rollout.size() < frames.size()) return Positionsd(0, 3);  // diverged
    return SandOf(rollout.back(), placement_.particle_type());
  }

  bool HasGradient() const override { return true; }

  Positionsd FinalSandAndGradient(const std::vector<CupPose>& poses,
                                  const std::function<Positionsd(const Positionsd&)>& d_loss,
                                  std::vector<CupPose>* d_poses) const override {
    GRAIN_CHECK(static_cast<int>(poses.size()) > model_.features.C + 1);
    PoseRolloutOptions options;
    options.checkpoint_every = arithmetic_.checkpoint_every;
    options.graphs = arithmetic_.graphs;
    Positionsd sand;
    if (arithmetic_.in_double) {
      RolloutAlongPoses<double>(
          model_, network_double_, placement_, poses,
          [&](const Positionsd& last) { return Spread(d_loss(sand = Sand(last))).eval(); }, d_poses, options);
    } else {
      RolloutAlongPoses<float>(
          model_, model_.network, placement_, poses,
          [&](const Positionsf& last) { return Spread(d_loss(sand = Sand(last))).cast<float>().eval(); }, d_poses,
          options, pack_.get());
    }
    return sand;  // empty when the rollout diverged (d_loss was not called)
  }

  Positionsd InitialSand() const override { return SandOf(placement_.start(), placement_.particle_type()); }
  std::string Name() const override { return "gns"; }

 private:
  template <class T>
  Positionsd Sand(const Positions<T>& frame) const {
    Positionsd sand(0, 3);
    const std::vector<int>& type = placement_.particle_type();
    sand.resize(std::count(type.begin(), type.end(), 0), 3);
    Eigen::Index row = 0;
    for (size_t i = 0; i < type.size(); ++i) {
      if (type[i] == 0) sand.row(row++) = frame.row(static_cast<Eigen::Index>(i)).template cast<double>();
    }
    return sand;
  }
  // A gradient of the sand's rows as one of the whole frame's (the cup rows 0).
  Positionsd Spread(const Positionsd& d_sand) const {
    const std::vector<int>& type = placement_.particle_type();
    Positionsd d = Positionsd::Zero(static_cast<Eigen::Index>(type.size()), 3);
    GRAIN_CHECK(d_sand.rows() == std::count(type.begin(), type.end(), 0));
    Eigen::Index row = 0;
    for (size_t i = 0; i < type.size(); ++i) {
      if (type[i] == 0) d.row(static_cast<Eigen::Index>(i)) = d_sand.row(row++);
    }
    return d;
  }

  LearnedSimulator model_;
  CupPlacement placement_;
  GnsArithmetic arithmetic_;
  NetworkParameters<double> network_double_;
  std::shared_ptr<const NetworkPack> pack_;  // bf16: the weights packed for both sweeps
};

class MpmDynamics : public Dynamics {
 public:
  MpmDynamics(const MpmConfig& config, const MpmScene& scene)
      : config_(config), scene_(scene), simulator_(config, scene) {}

  Positionsd FinalSand(const std::vector<CupPose>& poses) const override {
    CupTrajectory trajectory;
    trajectory.poses = poses;
    // Exactly the plan's frames: the study's simulator records config.frames.
    if (static_cast<int>(poses.size()) != config_.frames) {
      MpmConfig config = config_;
      config.frames = static_cast<int>(poses.size());
      const MpmRun run = MpmSimulator(config, scene_).Run(trajectory);
      if (run.status != JobStatus::kOk || run.sand.empty()) return Positionsd(0, 3);
      return run.sand.back();
    }
    const MpmRun run = simulator_.Run(trajectory);
    if (run.status != JobStatus::kOk || run.sand.empty()) return Positionsd(0, 3);
    return run.sand.back();
  }

  Positionsd InitialSand() const override {
    CupTrajectory still;
    still.poses.assign(1, CupPose{});
    const MpmRun run = simulator_.Run(still);
    return run.sand.empty() ? simulator_.SampleSand() : run.sand.front();
  }
  std::string Name() const override { return "mpm"; }

 private:
  MpmConfig config_;
  MpmScene scene_;
  MpmSimulator simulator_;
};

}  // namespace

std::unique_ptr<Dynamics> MakeGnsDynamics(const LearnedSimulator& model, const Positionsf& start,
                                          const std::vector<int>& particle_type, const CupConfig& cup,
                                          const GnsArithmetic& arithmetic) {
  return std::make_unique<GnsDynamics>(model, start, particle_type, cup, arithmetic);
}

std::unique_ptr<Dynamics> MakeMpmDynamics(const MpmConfig& config, const MpmScene& scene) {
  return std::make_unique<MpmDynamics>(config, scene);
}

}  // namespace grain
