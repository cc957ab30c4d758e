#include "planning/dynamics.h"

#include "common/error.h"
#include "models/gns/evaluate.h"

namespace grain {
namespace {

class GnsDynamics : public Dynamics {
 public:
  GnsDynamics(const LearnedSimulator& model, const Positionsf& start, const std::vector<int>& particle_type,
              const CupConfig& cup_config)
      : model_(model), start_(start), type_(particle_type), cup_(cup_config) {
    GRAIN_CHECK(static_cast<Eigen::Index>(type_.size()) == start_.rows());
    // The cup's particles in the cup frame, from where they are at the rest pose.
    const PosedCup rest = cup_.At({0, 0});
    for (size_t i = 0; i < type_.size(); ++i) {
      if (type_[i] != 0) {
        rigid_.push_back(static_cast<int>(i));
        local_.push_back(rest.ToLocal(start_.row(static_cast<Eigen::Index>(i)).cast<double>().transpose()));
      }
    }
  }

  Positionsd FinalSand(const std::vector<CupPose>& poses) const override {
    const int C = model_.features.C;
    GRAIN_CHECK(static_cast<int>(poses.size()) > C + 1);
    // Frames of the cup's particles along the poses; the sand rows of frames after C are
    // predicted by the rollout (their values here are not read).
    std::vector<Positionsf> frames(poses.size(), start_);
    for (size_t t = 0; t < poses.size(); ++t) {
      const PosedCup posed = cup_.At(poses[t]);
      for (size_t k = 0; k < rigid_.size(); ++k)
        frames[t].row(rigid_[k]) = posed.ToWorld(local_[k]).transpose().cast<float>();
    }
    const std::vector<Positionsf> rollout = Rollout(model_, frames, type_, poses);
    if (rollout.size() < frames.size()) return Positionsd(0, 3);  // diverged
    return SandOf(rollout.back(), type_);
  }

  Positionsd InitialSand() const override { return SandOf(start_, type_); }
  std::string Name() const override { return "gns"; }

 private:
  LearnedSimulator model_;
  Positionsf start_;
  std::vector<int> type_;
  Cup cup_;
  std::vector<int> rigid_;
  std::vector<Eigen::Vector3d> local_;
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
                                          const std::vector<int>& particle_type, const CupConfig& cup) {
  return std::make_unique<GnsDynamics>(model, start, particle_type, cup);
}

std::unique_ptr<Dynamics> MakeMpmDynamics(const MpmConfig& config, const MpmScene& scene) {
  return std::make_unique<MpmDynamics>(config, scene);
}

}  // namespace grain
