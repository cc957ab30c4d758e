#pragma once
// Evaluation of a learned simulator on held-out trajectories (issue 4; paper Sec. IV-D):
// roll out from the first C + 1 frames over the whole horizon and compare the sand with the
// simulator's, frame by frame.
#include <optional>
#include <string>
#include <vector>

#include "common/job_status.h"
#include "formats/dataset.h"
#include "metrics/sinkhorn.h"
#include "models/gns/rollout.h"
#include "scene/cup.h"

namespace grain {

struct EvaluationOptions {
  SinkhornOptions sinkhorn;                             // the paper's settings by default (p 2, blur 0.05)
  bool per_frame_sinkhorn = true;                       // S_eps of every predicted frame (else the last only)
  bool exact_w2 = true;                                 // exact W2 of the final frame
  std::vector<int> horizons = {1, 5, 10, 20, 50, 100};  // position-MSE horizons (LagrangeBench)
  double frame_seconds = 0.01;                          // s between frames (metadata dt): g per frame^2
  int resting_frames = 50;                              // one-step frames of the resting-sand bias
  double probe_shift = 0.002;                           // m the sand is lowered by for the wall's stiffness
  double contact_distance = 0.01;                       // m from the cup's solid: sand in contact with it
};

struct RolloutEvaluation {
  JobStatus status = JobStatus::kOk;  // failed when the rollout became non-finite
  std::string reason;
  int steps = 0;                               // predicted frames
  std::vector<double> sinkhorn;                // S_eps(truth, rollout) of predicted frame 1, 2, ..
  double mean_sinkhorn = 0;                    // their mean: the paper's ablation measure
  std::vector<double> mse;                     // m^2, mean over sand and axes, of each predicted frame
  std::vector<std::pair<int, double>> mse_at;  // (horizon, MSE) for the horizons reached
  double final_sinkhorn = 0;                   // S_eps of the last frame
  double final_w2 = 0;                         // m, exact W2 of the last frame (0 when not computed)
  int leaked = 0;                              // sand particles the rollout moved through the cup wall
  int truth_leaked = 0;                        // the same count on the simulator's frames
  // Containment (issue 22), with a cup: per predicted frame, the share of the sand the
  // simulator has in the cup's cavity that the rollout has outside it (NaN where the
  // simulator has none there), and its mean over the frames where it has some (NaN: none).
  std::vector<double> cavity_outside;
  double mean_cavity_outside = 0;
  // Resting sand, one step along the true history (no rollout), over the first
  // resting_frames frames: the predicted minus the true acceleration of sand at rest in the
  // cup (in the cavity, moving with the cup within 0.02 m/s), in units of g, averaged over
  // those particles and frames, and how far that vertical bias alone carries a particle in
  // resting_frames frames (m, 0.5 a t^2, signed: negative is down).
  int resting_samples = 0;
  double resting_bias_z_g = 0;     // vertical component (negative: the model lets it sink)
  double resting_bias_norm_g = 0;  // mean norm of the error
  double resting_drift = 0;        // m
  // The wall's learned stiffness: the same steps with the sand's whole history lowered by
  // probe_shift (its velocities unchanged, the cup where it is), and the change of the
  // predicted vertical acceleration per metre of that shift, per frame^2 (positive: pushed
  // back up), over the resting sand within contact_distance of the cup's solid. A model that
  // holds the sand needs it well above 0: the sand then moves bias / stiffness until the push
  // balances the bias (`resting_balance`, m, signed as the bias; NaN when the stiffness is
  // not positive: nothing stops it).
  int contact_samples = 0;
  double resting_stiffness = 0;  // per frame^2
  double resting_balance = 0;    // m
  double seconds_per_step = 0;   // wall time of one learned step
};

// The sand rows (type 0) of `positions`, in double.
Positionsd SandOf(const Positionsf& positions, const std::vector<int>& particle_type);

// Scores a predicted sequence of sand clouds against the simulator's: `predicted[k]` and
// `actual[k]` are the same frame (predicted step k + 1). Per-frame (or last-frame)
// Sinkhorn divergence and its mean, the last frame's exact W2; with `paired` (the same
// particles in the same order in both) the position MSE of every frame and at the
// horizons, else no MSE (`mse` and `mse_at` empty: particles of two samplings have no
// one-to-one correspondence). Leakage and timing are left at 0.
// Requires: predicted.size() == actual.size() >= 1, every cloud non-empty and finite.
RolloutEvaluation ScoreSandFrames(const std::vector<Positionsd>& predicted, const std::vector<Positionsd>& actual,
                                  const EvaluationOptions& options, bool paired);

// Rolls `model` out along `truth` (its cup particles follow `truth`) and compares. With a
// cup, counts leakage (Cup::TrackLeak) from the recorded cup poses, the cavity share per
// frame and the resting-sand bias.
// Requires: truth longer than C + 1 frames.
RolloutEvaluation EvaluateRollout(const LearnedSimulator& model, const Trajectory& truth,
                                  const EvaluationOptions& options, const Cup* cup,
                                  std::vector<Positionsf>* rollout = nullptr);

}  // namespace grain
