#include "runner/pipeline/evaluation_records.h"

namespace grain {

TrajectoryRecord TrajectoryOf(size_t index, const RolloutEvaluation& e) {
  TrajectoryRecord t;
  t.index = static_cast<int>(index);
  t.status = e.status;
  t.reason = e.reason;
  t.steps = e.steps;
  if (e.status == JobStatus::kOk) {
    t.mean_sinkhorn = e.mean_sinkhorn;
    t.final_sinkhorn = e.final_sinkhorn;
    t.final_w2 = e.final_w2;
    if (!e.mse.empty()) t.mse_at = e.mse_at;
    t.leaked = e.leaked;
    t.truth_leaked = e.truth_leaked;
    if (!e.cavity_outside.empty()) {
      TrajectoryRecord::Containment c;
      c.mean_cavity_outside = e.mean_cavity_outside;  // NaN (null) when no frame had cavity sand
      c.resting_samples = e.resting_samples;
      c.resting_bias_z_g = e.resting_bias_z_g;
      c.resting_bias_norm_g = e.resting_bias_norm_g;
      c.resting_drift = e.resting_drift;
      c.contact_samples = e.contact_samples;
      c.resting_stiffness = e.resting_stiffness;
      c.resting_balance = e.resting_balance;
      c.cavity_outside = e.cavity_outside;
      t.containment = c;
    }
  }
  t.sinkhorn = e.sinkhorn;
  t.mse = e.mse;
  return t;
}

}  // namespace grain
