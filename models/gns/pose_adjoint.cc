#include "models/gns/pose_adjoint.h"

#include <algorithm>
#include <map>

#include "common/error.h"
#include "models/gns/unroll.h"

namespace grain {

CupPlacement::CupPlacement(const Positionsf& start, const std::vector<int>& particle_type, const CupConfig& cup)
    : start_(start), type_(particle_type), cup_(cup) {
  GRAIN_CHECK(static_cast<Eigen::Index>(type_.size()) == start_.rows());
  const PosedCup rest = cup_.At({0, 0});
  for (size_t i = 0; i < type_.size(); ++i) {
    if (type_[i] == 0) continue;
    rigid_.push_back(static_cast<int>(i));
    local_.push_back(rest.ToLocal(start_.row(static_cast<Eigen::Index>(i)).cast<double>().transpose()));
  }
}

template <class T>
Positions<T> CupPlacement::Frame(const CupPose& pose) const {
  Positions<T> frame = start_.cast<T>();
  const PosedCup posed = cup_.At(pose);
  for (size_t k = 0; k < rigid_.size(); ++k) frame.row(rigid_[k]) = posed.ToWorld(local_[k]).transpose().cast<T>();
  return frame;
}

template <class T>
CupPose CupPlacement::Backward(const CupPose& pose, const Positions<T>& d_frame) const {
  const PosedCup posed = cup_.At(pose);
  CupPose d;
  for (size_t k = 0; k < rigid_.size(); ++k) {
    const Eigen::Vector3d g = d_frame.row(rigid_[k]).transpose().template cast<double>();
    const Eigen::Vector3d r = posed.ToWorld(local_[k]) - posed.pivot;
    d.translation += g.y();
    d.rotation += g.dot(Eigen::Vector3d(0, -r.z(), r.y()));  // e_x x r
  }
  return d;
}

namespace {

// The forward sweep, the stored frames and the backward sweep of RolloutAlongPoses.
template <class T>
class PoseRollout {
 public:
  PoseRollout(const LearnedSimulator& model, const NetworkParameters<T>& network, const CupPlacement& placement,
              const std::vector<CupPose>& poses, const PoseRolloutOptions& options, const NetworkPack* pack,
              PoseRolloutCost* cost)
      : model_(model),
        network_(network),
        placement_(placement),
        poses_(poses),
        C_(model.features.C),
        frames_(static_cast<int>(poses.size())),
        every_(options.checkpoint_every),
        graphs_(options.graphs),
        pack_(pack),
        cost_(cost) {
    GRAIN_CHECK(frames_ > C_ + 1 && every_ >= 1);
    record_ = graphs_ != nullptr && graphs_->empty();
    GRAIN_CHECK((graphs_ == nullptr || record_ || static_cast<int>(graphs_->size()) == frames_ - 1 - C_));
  }

  // The last frame (0 rows when a frame diverged); keeps the checkpoints' windows.
  Positions<T> Forward() {
    for (int t = 0; t <= C_; ++t) stored_[t] = Given(t);
    std::vector<Positions<T>> recent;
    for (int t = 0; t <= C_; ++t) recent.push_back(stored_[t]);
    for (int s = C_; s + 1 < frames_; ++s) {
      Positions<T> next = Step(recent, s, nullptr);
      ++cost_->forward_steps;
      if (Diverged(model_, next.template cast<float>())) {
        if (record_) graphs_->clear();
        return Positions<T>(0, 3);
      }
      recent.erase(recent.begin());
      recent.push_back(std::move(next));
      // The window of C + 1 frames ending at the next checkpoint's step is stored.
      const int next_checkpoint = C_ + ((s + 1 - C_ + every_ - 1) / every_) * every_;
      if (s + 1 >= next_checkpoint - C_ && next_checkpoint <= frames_ - 2) {
        stored_[s + 1] = recent.back();
      }
      Held(0);
    }
    return recent.back();
  }

  // dL/d(poses), given dL/d(the last frame).
  std::vector<CupPose> Backward(const Positions<T>& d_last) {
    std::vector<CupPose> d_poses(poses_.size());
    d_frames_[frames_ - 1] = d_last;
    const int last_step = frames_ - 2;
    for (int start = C_ + ((last_step - C_) / every_) * every_; start >= C_; start -= every_) {
      const int end = std::min(start + every_, frames_ - 1);  // steps start .. end - 1
      // The segment's frames start + 1 .. end - 1, from the stored window ending at start.
      std::map<int, Positions<T>> segment;
      for (int s = start; s + 1 < end; ++s) {
        segment[s + 1] = Step(Window(s, segment), s, nullptr);
        ++cost_->forward_steps;
      }
      Held(static_cast<long long>(segment.size()));
      for (int s = end - 1; s >= start; --s) BackwardStep(s, segment, &d_poses);
      for (auto it = stored_.upper_bound(start - 1); it != stored_.end();) {
        it = it->first > C_ ? stored_.erase(it) : std::next(it);
      }
    }
    for (int t = 0; t <= C_; ++t) {
      const CupPose d = placement_.Backward(poses_[t], DFrame(t));
      d_poses[t].rotation += d.rotation, d_poses[t].translation += d.translation;
    }
    return d_poses;
  }

 private:
  Positions<T> Given(int t) const { return placement_.Frame<T>(poses_[t]); }

  CupMotion MotionAt(int s) const { return CupMotionOf(poses_, s, model_.PastPoses()); }

  Positions<T> Step(const std::vector<Positions<T>>& history, int s, StepTape<T>* tape) {
    StepTape<T> own;
    if (tape == nullptr) tape = &own;
    const CupMotion motion = MotionAt(s);
    const bool given = graphs_ != nullptr && static_cast<int>(graphs_->size()) > s - C_;
    Positions<T> next = StepForward(model_, network_, history, Given(s + 1), placement_.particle_type(), &motion, tape,
                                    pack_, true, given ? &(*graphs_)[s - C_] : nullptr);
    if (record_ && !given) graphs_->push_back(tape->graph);
    return next;
  }

  // Frames s - C .. s, from the stored ones and the segment's.
  std::vector<Positions<T>> Window(int s, const std::map<int, Positions<T>>& segment) const {
    std::vector<Positions<T>> window;
    for (int t = s - C_; t <= s; ++t) {
      const auto kept = stored_.find(t);
      window.push_back(kept != stored_.end() ? kept->second : segment.at(t));
    }
    return window;
  }

  Positions<T>& DFrame(int t) {
    Positions<T>& d = d_frames_[t];
    if (d.rows() == 0) d = Positions<T>::Zero(placement_.start().rows(), 3);
    return d;
  }

  void BackwardStep(int s, const std::map<int, Positions<T>>& segment, std::vector<CupPose>* d_poses) {
    const std::vector<Positions<T>> history = Window(s, segment);
    StepTape<T> tape;
    const CupMotion motion = MotionAt(s);
    Step(history, s, &tape);
    ++cost_->taped_steps;
    std::vector<Positions<T>> d_history;
    for (int t = s - C_; t <= s; ++t) d_history.push_back(std::move(DFrame(t)));
    Positions<T> d_next_rigid = Positions<T>::Zero(history.back().rows(), 3);
    CupMotionGradient d_motion{{}, {}, std::vector<CupPose>(motion.past.size())};
    StepBackward(model_, network_, history, placement_.particle_type(), &motion, tape, DFrame(s + 1), &d_history,
                 static_cast<NetworkParameters<T>*>(nullptr), pack_, &d_next_rigid, &d_motion);
    for (int t = s - C_; t <= s; ++t) d_frames_[t] = std::move(d_history[t - (s - C_)]);
    const auto add = [&](int t, const CupPose& d) {
      (*d_poses)[t].rotation += d.rotation, (*d_poses)[t].translation += d.translation;
    };
    add(s, d_motion.now);
    add(s + 1, d_motion.next);
    for (size_t j = 0; j < d_motion.past.size(); ++j)
      add(s - static_cast<int>(d_motion.past.size() - j), d_motion.past[j]);
    // Frame s + 1 is now complete: its cup rows (read as positions by the later steps, and
    // as this step's control inputs) to its pose.
    Positions<T>& d_next = DFrame(s + 1);
    d_next += d_next_rigid;
    add(s + 1, placement_.Backward(poses_[s + 1], d_next));
    Held(static_cast<long long>(segment.size()));
    d_frames_.erase(s + 1);
  }

  void Held(long long extra) {
    cost_->peak_frames =
        std::max(cost_->peak_frames, static_cast<long long>(stored_.size() + d_frames_.size()) + extra + C_ + 1);
  }

  const LearnedSimulator& model_;
  const NetworkParameters<T>& network_;
  const CupPlacement& placement_;
  const std::vector<CupPose>& poses_;
  const int C_, frames_, every_;
  std::vector<Graph>* graphs_;
  bool record_ = false;
  const NetworkPack* pack_;
  PoseRolloutCost* cost_;
  std::map<int, Positions<T>> stored_;    // the checkpoints' windows (and frames 0 .. C)
  std::map<int, Positions<T>> d_frames_;  // dL/d(frame t), while some step still adds to it
};

}  // namespace

template <class T>
Positions<T> RolloutAlongPoses(const LearnedSimulator& model, const NetworkParameters<T>& network,
                               const CupPlacement& placement, const std::vector<CupPose>& poses,
                               const std::function<Positions<T>(const Positions<T>&)>& d_last,
                               std::vector<CupPose>* d_poses, const PoseRolloutOptions& options,
                               const NetworkPack* pack, PoseRolloutCost* cost) {
  GRAIN_CHECK((pack == nullptr || std::is_same_v<T, float>));
  GRAIN_CHECK((model.precision != Precision::kBf16 || !std::is_same_v<T, float> || pack != nullptr));
  PoseRolloutCost own;
  PoseRollout<T> rollout(model, network, placement, poses, options, pack, cost ? cost : &own);
  Positions<T> last = rollout.Forward();
  if (last.rows() == 0 || !d_last || d_poses == nullptr) return last;
  const Positions<T> d = d_last(last);
  GRAIN_CHECK(d.rows() == last.rows());
  *d_poses = rollout.Backward(d);
  return last;
}

template Positionsf CupPlacement::Frame(const CupPose&) const;
template Positionsd CupPlacement::Frame(const CupPose&) const;
template CupPose CupPlacement::Backward(const CupPose&, const Positionsf&) const;
template CupPose CupPlacement::Backward(const CupPose&, const Positionsd&) const;
template Positionsf RolloutAlongPoses(const LearnedSimulator&, const NetworkParameters<float>&, const CupPlacement&,
                                      const std::vector<CupPose>&, const std::function<Positionsf(const Positionsf&)>&,
                                      std::vector<CupPose>*, const PoseRolloutOptions&, const NetworkPack*,
                                      PoseRolloutCost*);
template Positionsd RolloutAlongPoses(const LearnedSimulator&, const NetworkParameters<double>&, const CupPlacement&,
                                      const std::vector<CupPose>&, const std::function<Positionsd(const Positionsd&)>&,
                                      std::vector<CupPose>*, const PoseRolloutOptions&, const NetworkPack*,
                                      PoseRolloutCost*);

}  // namespace grain
