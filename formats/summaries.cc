#include "formats/summaries.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "common/error.h"
#include "formats/json_reader.h"
#include "formats/manifest.h"

namespace grain {
namespace {

namespace fs = std::filesystem;
using record_json::json;
using record_json::Reader;

// ---- writing: the keys in the order the summaries have always had them ----

json Nullable(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json Header(const SummaryHeader& header) {
  json out;
  out["stage"] = header.stage;
  out["status"] = ToString(header.status);
  out["reason"] = header.reason;
  return out;
}

// Keys in alphabetical order, as the summaries have always had them.
void PutProvenance(const Provenance& provenance, json* out) {
  (*out)["provenance"] = nlohmann::json::parse(record_json::ProvenanceObject(provenance).dump());
}

json Pairs(const std::vector<std::pair<std::string, std::string>>& pairs) {
  json out = json::object();
  for (const auto& [key, value] : pairs) out[key] = value;
  return out;
}

json Poses(const std::vector<PoseRecord>& poses) {
  json out = json::array();
  for (const PoseRecord& p : poses) out.push_back(json::array({p[0], p[1]}));
  return out;
}

json TrajectoryObject(const TrajectoryRecord& t) {
  json out;
  out["index"] = t.index;
  out["status"] = ToString(t.status);
  out["reason"] = t.reason;
  out["steps"] = t.steps;
  if (t.ok()) {
    out["mean_sinkhorn"] = t.mean_sinkhorn;
    out["final_sinkhorn"] = t.final_sinkhorn;
    out["final_w2"] = t.final_w2;
    if (t.mse_at) {
      json at = json::object();
      for (const auto& [horizon, mse] : *t.mse_at) at[std::to_string(horizon)] = mse;
      out["mse_at"] = at;
    }
    out["leaked"] = t.leaked;
    out["truth_leaked"] = t.truth_leaked;
    if (t.containment) {
      const TrajectoryRecord::Containment& c = *t.containment;
      out["mean_cavity_outside"] = c.mean_cavity_outside;
      out["resting_samples"] = c.resting_samples;
      out["resting_bias_z_g"] = c.resting_bias_z_g;
      out["resting_bias_norm_g"] = c.resting_bias_norm_g;
      out["resting_drift"] = c.resting_drift;
      out["contact_samples"] = c.contact_samples;
      if (c.contact_samples > 0) {
        out["resting_stiffness"] = c.resting_stiffness;
        out["resting_balance"] = c.resting_balance;
      }
      out["cavity_outside"] = c.cavity_outside;
    }
  }
  out["sinkhorn"] = t.sinkhorn;
  out["mse"] = t.mse;
  if (t.sand) out["sand"] = *t.sand;
  if (t.gns_seconds_per_step) out["gns_seconds_per_step"] = *t.gns_seconds_per_step;
  if (t.mpm_seconds_per_frame) out["mpm_seconds_per_frame"] = *t.mpm_seconds_per_frame;
  if (t.speedup) out["speedup"] = *t.speedup;
  return out;
}

json SplitObject(const SplitScores& s) {
  json out;
  out["trajectories"] = s.trajectories;
  out["ok"] = s.ok;
  out["mean_sinkhorn"] = Nullable(s.mean_sinkhorn);
  out["final_sinkhorn"] = Nullable(s.final_sinkhorn);
  out["final_w2"] = Nullable(s.final_w2);
  if (s.has_containment) {
    out["most_leaked"] = s.most_leaked ? json(*s.most_leaked) : json(nullptr);
    out["mean_cavity_outside"] = Nullable(s.mean_cavity_outside);
    out["resting_bias_z_g"] = Nullable(s.resting_bias_z_g);
    out["resting_drift"] = Nullable(s.resting_drift);
    out["resting_stiffness"] = Nullable(s.resting_stiffness);
  }
  if (s.has_speedup) out["speedup"] = Nullable(s.speedup);
  json records = json::array();
  for (const TrajectoryRecord& t : s.per_trajectory) records.push_back(TrajectoryObject(t));
  out["per_trajectory"] = records;
  return out;
}

json Splits(const NamedSplits& splits) {
  json out = json::object();
  for (const auto& [name, scores] : splits) out[name] = SplitObject(scores);
  return out;
}

json Write(const SimulateSummary& s) {
  json out = Header(s.header);
  out["split"] = s.split;
  out["index"] = s.index;
  out["family"] = s.family;
  out["seed"] = s.seed;
  out["frames_recorded"] = s.frames_recorded;
  out["particles"] = {{"sand", s.sand}, {"cup", s.cup}};
  out["leaked"] = s.leaked;
  out["held_at_domain_edge"] = s.held_at_domain_edge;
  out["dt"] = s.dt;
  out["substeps_per_frame"] = s.substeps_per_frame;
  out["seconds"] = s.seconds;
  out["timings"] = {{"p2g", s.p2g}, {"grid", s.grid}, {"g2p", s.g2p}, {"collider", s.collider}};
  out["particle_substeps_per_second"] = s.particle_substeps_per_second;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const DatasetSummary& s) {
  json out = Header(s.header);
  json counts = json::object();
  for (const auto& [split, n] : s.trajectories) counts[split] = n;
  out["trajectories"] = counts;
  json dropped = json::array();
  for (const DatasetSummary::Dropped& d : s.dropped)
    dropped.push_back({{"trajectory", d.trajectory}, {"reason", d.reason}});
  out["dropped"] = dropped;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const TrainSummary& s) {
  json out = Header(s.header);
  out["name"] = s.name;
  out["axes"] = s.axes;
  out["config"] = s.config;
  out["precision"] = s.precision;
  if (!s.bf16_kernel.empty()) out["bf16_kernel"] = s.bf16_kernel;
  out["steps"] = s.steps;
  out["steps_per_epoch"] = s.steps_per_epoch;
  out["kept_epoch"] = s.kept_epoch;
  out["seconds"] = s.seconds;
  out["epoch_loss"] = s.epoch_loss;
  json validation = json::array();
  for (const TrainSummary::Validation& v : s.validation) {
    validation.push_back({{"epoch", v.epoch},
                          {"one_step_loss", v.one_step_loss},
                          {"rollout_final_sinkhorn", v.rollout_final_sinkhorn},
                          {"rollout_mean_sinkhorn", v.rollout_mean_sinkhorn},
                          {"rollout_mse", v.rollout_mse}});
  }
  out["validation"] = validation;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const EvaluateSummary& s) {
  json out = Header(s.header);
  if (!s.evaluated) {
    out["name"] = s.name;
    return out;
  }
  out["checkpoint"] = s.checkpoint;
  out["name"] = s.name;
  out["precision"] = s.precision;
  if (!s.bf16_kernel.empty()) out["bf16_kernel"] = s.bf16_kernel;
  out["cup_contact"] = s.cup_contact;
  out["splits"] = Splits(s.splits);
  PutProvenance(s.provenance, &out);
  if (s.in_study) {
    out["axes"] = s.axes;
    out["train"] = s.train;
    out["mpm_threads"] = s.mpm_threads;
  }
  return out;
}

json Write(const BaselineSummary& s) {
  json out = Header(s.header);
  out["start_frame"] = s.start_frame;
  out["coarse_dx"] = s.coarse_dx;
  json baselines = json::object();
  for (const auto& [name, b] : s.baselines) {
    json entry;
    entry["splits"] = Splits(b.splits);
    if (b.sand_particles) {
      entry["sand_particles"] = *b.sand_particles;
      entry["seconds_per_frame"] = b.seconds_per_frame;
    }
    baselines[name] = entry;
  }
  out["baselines"] = baselines;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const PlanSummary& s) {
  json out = Header(s.header);
  if (!s.planned) return out;
  out["case"] = json::parse(s.target_case);
  out["seed"] = s.seed;
  out["planner"] = s.planner;
  out["dynamics"] = s.dynamics;
  out["checkpoint"] = s.checkpoint;
  if (s.precision) {
    out["precision"] = *s.precision;
    if (!s.bf16_kernel.empty()) out["bf16_kernel"] = s.bf16_kernel;
    out["cup_contact"] = s.cup_contact.value_or("");
  }
  out["sinkhorn_initial_state"] = s.sinkhorn_initial_state;
  out["sinkhorn_initial_trajectory"] = Nullable(s.sinkhorn_initial_trajectory);
  out["sinkhorn_optimal"] = Nullable(s.sinkhorn_optimal);
  out["J_initial"] = Nullable(s.J_initial);
  out["J_optimal"] = Nullable(s.J_optimal);
  out["rollouts"] = s.rollouts;
  if (s.gradients) out["gradients"] = *s.gradients;
  if (s.rollout_equivalents) out["rollout_equivalents"] = *s.rollout_equivalents;
  out["seconds"] = s.seconds;
  out["stop"] = s.stop;
  out["z"] = s.z;
  out["z_initial"] = s.z_initial;
  out["via_points"] = Poses(s.via_points);
  out["dense"] = Poses(s.dense);
  out["dense_initial"] = Poses(s.dense_initial);
  json history = json::array();
  for (const PlanSummary::Step& r : s.history) {
    json step = {{"iteration", r.iteration}, {"best", r.best},
                 {"median", r.median},       {"best_so_far", Nullable(r.best_so_far)},
                 {"sigma", r.sigma},         {"condition", r.condition},
                 {"rollouts", r.rollouts},   {"seconds", r.seconds}};
    if (r.gradients) step["gradients"] = *r.gradients;
    if (r.equivalents) step["equivalents"] = *r.equivalents;
    history.push_back(step);
  }
  out["history"] = history;
  out["problem"] = s.problem;
  out["planner_config"] = s.planner_config;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const ExecuteSummary& s) {
  json out;
  out["stage"] = s.header.stage;
  out["plan"] = s.plan;
  out["status"] = ToString(s.header.status);
  out["reason"] = s.header.reason;
  if (!s.executed) return out;
  out["sinkhorn_executed_optimal"] = Nullable(s.sinkhorn_executed_optimal);
  out["sinkhorn_executed_initial"] = Nullable(s.sinkhorn_executed_initial);
  out["sinkhorn_predicted_optimal"] = Nullable(s.sinkhorn_predicted_optimal);
  out["seconds"] = s.seconds;
  PutProvenance(s.provenance, &out);
  return out;
}

json Write(const RenderSummary& s) {
  json out = Header(s.header);
  if (s.images) out["images"] = Pairs(*s.images);
  if (s.video) out["video"] = *s.video;
  if (s.video_error) out["video_error"] = *s.video_error;
  if (s.frame) out["frame"] = *s.frame;
  if (s.seconds) out["seconds"] = *s.seconds;
  if (s.provenance) PutProvenance(*s.provenance, &out);
  out["for"] = s.subject;
  if (s.captions) out["captions"] = Pairs(*s.captions);
  return out;
}

// ---- reading: absent keys (older grains) get the types' defaults ----

std::optional<double> OptionalNumber(const Reader& r, const std::string& key) {
  if (!r.Has(key) || r.At(key).value().is_null()) return std::nullopt;
  return r.At(key).Number();
}
double NumberOrNull(const Reader& r, const std::string& key) { return r.Has(key) ? r.At(key).NumberOrNull() : kNull; }
// Absent: `otherwise`; null (a non-finite value written): NaN.
double NumberOr(const Reader& r, const std::string& key, double otherwise) {
  return r.Has(key) ? r.At(key).NumberOrNull() : otherwise;
}
// A count written as an integer; older grains' numbers are taken as they were (truncated).
long long CountOf(const Reader& r) {
  return r.value().is_number_integer() ? r.Long() : static_cast<long long>(r.Number());
}
std::vector<std::string> StringsOr(const Reader& r, const std::string& key) {
  return r.Has(key) ? r.At(key).Strings() : std::vector<std::string>{};
}
std::vector<std::pair<std::string, std::string>> StringPairs(const Reader& r) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const std::string& key : r.Keys()) out.emplace_back(key, r.At(key).String());
  return out;
}
std::vector<PoseRecord> PosesOf(const Reader& r, const std::string& key) {
  std::vector<PoseRecord> out;
  if (!r.Has(key)) return out;
  for (const Reader& pose : r.At(key).Items()) {
    const std::vector<double> v = pose.Numbers();
    if (v.size() != 2) pose.Fail("a pose [rotation, translation]");
    out.push_back({v[0], v[1]});
  }
  return out;
}
Provenance ProvenanceOr(const Reader& r) {
  return r.Has("provenance") ? record_json::ProvenanceOf(r.At("provenance")) : Provenance{};
}

TrajectoryRecord TrajectoryOf(const Reader& r) {
  TrajectoryRecord t;
  t.index = r.IntOr("index", 0);
  const std::string status = r.StringOr("status", "ok");
  if (!EnumFromString(status, &t.status)) r.At("status").Int();  // names the key
  t.reason = r.StringOr("reason", "");
  t.steps = r.IntOr("steps", 0);
  t.mean_sinkhorn = NumberOrNull(r, "mean_sinkhorn");
  t.final_sinkhorn = NumberOrNull(r, "final_sinkhorn");
  t.final_w2 = NumberOrNull(r, "final_w2");
  if (r.Has("mse_at")) {
    const Reader at = r.At("mse_at");
    t.mse_at.emplace();
    for (const std::string& horizon : at.Keys()) {
      int h = 0;
      try {
        h = std::stoi(horizon);
      } catch (const std::exception&) {
        at.At(horizon).Fail("a number under a key that is a horizon (a frame count)");
      }
      t.mse_at->emplace_back(h, at.At(horizon).NumberOrNull());
    }
  }
  t.leaked = r.IntOr("leaked", 0);
  t.truth_leaked = r.IntOr("truth_leaked", 0);
  if (r.Has("mean_cavity_outside")) {
    TrajectoryRecord::Containment c;
    c.mean_cavity_outside = NumberOrNull(r, "mean_cavity_outside");
    c.resting_samples = r.IntOr("resting_samples", 0);
    c.resting_bias_z_g = NumberOr(r, "resting_bias_z_g", 0);
    c.resting_bias_norm_g = NumberOr(r, "resting_bias_norm_g", 0);
    c.resting_drift = NumberOr(r, "resting_drift", 0);
    c.contact_samples = r.IntOr("contact_samples", 0);
    c.resting_stiffness = NumberOr(r, "resting_stiffness", 0);
    c.resting_balance = NumberOrNull(r, "resting_balance");
    if (r.Has("cavity_outside")) c.cavity_outside = r.At("cavity_outside").Numbers();
    t.containment = c;
  }
  if (r.Has("sinkhorn")) t.sinkhorn = r.At("sinkhorn").Numbers();
  if (r.Has("mse")) t.mse = r.At("mse").Numbers();
  if (r.Has("sand")) t.sand = r.At("sand").Long();
  t.gns_seconds_per_step = OptionalNumber(r, "gns_seconds_per_step");
  t.mpm_seconds_per_frame = OptionalNumber(r, "mpm_seconds_per_frame");
  t.speedup = OptionalNumber(r, "speedup");
  return t;
}

SplitScores SplitOf(const Reader& r) {
  SplitScores s;
  s.trajectories = r.IntOr("trajectories", 0);
  s.ok = r.IntOr("ok", 0);
  s.mean_sinkhorn = OptionalNumber(r, "mean_sinkhorn");
  s.final_sinkhorn = OptionalNumber(r, "final_sinkhorn");
  s.final_w2 = OptionalNumber(r, "final_w2");
  s.has_containment = r.Has("most_leaked");
  if (s.has_containment && !r.At("most_leaked").value().is_null())
    s.most_leaked = static_cast<int>(CountOf(r.At("most_leaked")));
  s.mean_cavity_outside = OptionalNumber(r, "mean_cavity_outside");
  s.resting_bias_z_g = OptionalNumber(r, "resting_bias_z_g");
  s.resting_drift = OptionalNumber(r, "resting_drift");
  s.resting_stiffness = OptionalNumber(r, "resting_stiffness");
  s.has_speedup = r.Has("speedup");
  s.speedup = OptionalNumber(r, "speedup");
  if (r.Has("per_trajectory")) {
    for (const Reader& t : r.At("per_trajectory").Items()) s.per_trajectory.push_back(TrajectoryOf(t));
  }
  return s;
}

NamedSplits SplitsOf(const Reader& r) {
  NamedSplits splits;
  if (!r.Has("splits")) return splits;
  const Reader all = r.At("splits");
  for (const std::string& split : all.Keys()) splits.emplace_back(split, SplitOf(all.At(split)));
  return splits;
}

void Read(const Reader& r, SimulateSummary* s) {
  s->split = r.StringOr("split", "");
  s->index = r.IntOr("index", 0);
  s->family = r.StringOr("family", "");
  if (r.Has("seed")) s->seed = r.At("seed").Unsigned();
  if (r.Has("frames_recorded")) s->frames_recorded = r.At("frames_recorded").Long();
  if (r.Has("particles")) {
    s->sand = r.At("particles").IntOr("sand", 0);
    s->cup = r.At("particles").IntOr("cup", 0);
  }
  s->leaked = r.IntOr("leaked", 0);
  s->held_at_domain_edge = r.IntOr("held_at_domain_edge", 0);
  s->dt = NumberOr(r, "dt", 0);
  s->substeps_per_frame = r.IntOr("substeps_per_frame", 0);
  s->seconds = NumberOr(r, "seconds", 0);
  if (r.Has("timings")) {
    const Reader t = r.At("timings");
    s->p2g = NumberOr(t, "p2g", 0);
    s->grid = NumberOr(t, "grid", 0);
    s->g2p = NumberOr(t, "g2p", 0);
    s->collider = NumberOr(t, "collider", 0);
  }
  s->particle_substeps_per_second = NumberOr(r, "particle_substeps_per_second", 0);
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, DatasetSummary* s) {
  if (r.Has("trajectories")) {
    const Reader counts = r.At("trajectories");
    for (const std::string& split : counts.Keys()) s->trajectories.emplace_back(split, counts.At(split).Long());
  }
  if (r.Has("dropped")) {
    for (const Reader& d : r.At("dropped").Items())
      s->dropped.push_back({d.At("trajectory").String(), d.StringOr("reason", "")});
  }
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, TrainSummary* s) {
  s->name = r.StringOr("name", "");
  s->axes = StringsOr(r, "axes");
  s->config = r.StringOr("config", "");
  s->precision = r.StringOr("precision", "");
  s->bf16_kernel = r.StringOr("bf16_kernel", "");
  s->steps = r.IntOr("steps", 0);
  s->steps_per_epoch = r.IntOr("steps_per_epoch", 0);
  s->kept_epoch = r.IntOr("kept_epoch", 0);
  s->seconds = NumberOr(r, "seconds", 0);
  if (r.Has("epoch_loss")) s->epoch_loss = r.At("epoch_loss").Numbers();
  if (r.Has("validation")) {
    for (const Reader& v : r.At("validation").Items()) {
      s->validation.push_back({v.IntOr("epoch", 0), NumberOrNull(v, "one_step_loss"),
                               NumberOrNull(v, "rollout_final_sinkhorn"), NumberOrNull(v, "rollout_mean_sinkhorn"),
                               NumberOrNull(v, "rollout_mse")});
    }
  }
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, EvaluateSummary* s) {
  s->evaluated = r.Has("splits");
  s->checkpoint = r.StringOr("checkpoint", "");
  s->name = r.StringOr("name", "");
  s->precision = r.StringOr("precision", "");
  s->bf16_kernel = r.StringOr("bf16_kernel", "");
  s->cup_contact = r.StringOr("cup_contact", "");
  s->splits = SplitsOf(r);
  s->provenance = ProvenanceOr(r);
  s->in_study = r.Has("train");
  s->axes = StringsOr(r, "axes");
  s->train = r.StringOr("train", "");
  s->mpm_threads = r.IntOr("mpm_threads", 0);
}

void Read(const Reader& r, BaselineSummary* s) {
  s->start_frame = r.IntOr("start_frame", 0);
  s->coarse_dx = NumberOr(r, "coarse_dx", 0);
  if (r.Has("baselines")) {
    const Reader all = r.At("baselines");
    for (const std::string& name : all.Keys()) {
      const Reader b = all.At(name);
      BaselineSummary::Baseline baseline;
      baseline.splits = SplitsOf(b);
      if (b.Has("sand_particles")) baseline.sand_particles = b.At("sand_particles").Int();
      baseline.seconds_per_frame = NumberOrNull(b, "seconds_per_frame");
      s->baselines.emplace_back(name, std::move(baseline));
    }
  }
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, PlanSummary* s) {
  s->planned = r.Has("case");
  s->target_case = r.Has("case") ? r.At("case").value().dump() : "";
  if (r.Has("seed")) s->seed = r.At("seed").Unsigned();
  s->planner = r.StringOr("planner", "");
  s->dynamics = r.StringOr("dynamics", "");
  s->checkpoint = r.StringOr("checkpoint", "");
  if (r.Has("precision")) s->precision = r.At("precision").String();
  s->bf16_kernel = r.StringOr("bf16_kernel", "");
  if (r.Has("cup_contact")) s->cup_contact = r.At("cup_contact").String();
  s->sinkhorn_initial_state = NumberOrNull(r, "sinkhorn_initial_state");
  s->sinkhorn_initial_trajectory = OptionalNumber(r, "sinkhorn_initial_trajectory");
  s->sinkhorn_optimal = OptionalNumber(r, "sinkhorn_optimal");
  s->J_initial = OptionalNumber(r, "J_initial");
  s->J_optimal = OptionalNumber(r, "J_optimal");
  if (r.Has("rollouts")) s->rollouts = CountOf(r.At("rollouts"));
  if (r.Has("gradients")) s->gradients = CountOf(r.At("gradients"));
  s->rollout_equivalents = OptionalNumber(r, "rollout_equivalents");
  s->seconds = NumberOr(r, "seconds", 0);
  s->stop = r.StringOr("stop", "");
  if (r.Has("z")) s->z = r.At("z").Numbers();
  if (r.Has("z_initial")) s->z_initial = r.At("z_initial").Numbers();
  s->via_points = PosesOf(r, "via_points");
  s->dense = PosesOf(r, "dense");
  s->dense_initial = PosesOf(r, "dense_initial");
  if (r.Has("history")) {
    for (const Reader& h : r.At("history").Items()) {
      PlanSummary::Step step;
      step.iteration = h.IntOr("iteration", 0);
      step.best = NumberOrNull(h, "best");
      step.median = NumberOrNull(h, "median");
      step.best_so_far = OptionalNumber(h, "best_so_far");
      step.sigma = NumberOr(h, "sigma", 0);
      step.condition = NumberOr(h, "condition", 0);
      step.rollouts = CountOf(h.At("rollouts"));
      step.seconds = NumberOr(h, "seconds", 0);
      if (h.Has("gradients")) step.gradients = CountOf(h.At("gradients"));
      step.equivalents = OptionalNumber(h, "equivalents");
      s->history.push_back(step);
    }
  }
  s->problem = r.StringOr("problem", "");
  s->planner_config = r.StringOr("planner_config", "");
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, ExecuteSummary* s) {
  s->plan = r.StringOr("plan", "");
  s->executed = r.Has("sinkhorn_executed_optimal");
  s->sinkhorn_executed_optimal = OptionalNumber(r, "sinkhorn_executed_optimal");
  s->sinkhorn_executed_initial = OptionalNumber(r, "sinkhorn_executed_initial");
  s->sinkhorn_predicted_optimal = OptionalNumber(r, "sinkhorn_predicted_optimal");
  s->seconds = NumberOr(r, "seconds", 0);
  s->provenance = ProvenanceOr(r);
}

void Read(const Reader& r, RenderSummary* s) {
  if (r.Has("images")) s->images = StringPairs(r.At("images"));
  if (r.Has("video")) s->video = r.At("video").String();
  if (r.Has("video_error")) s->video_error = r.At("video_error").String();
  if (r.Has("frame")) s->frame = r.At("frame").Int();
  s->seconds = OptionalNumber(r, "seconds");
  if (r.Has("provenance")) s->provenance = record_json::ProvenanceOf(r.At("provenance"));
  s->subject = r.StringOr("for", "");
  if (r.Has("captions")) s->captions = StringPairs(r.At("captions"));
}

// `value` (the JSON of `file`) read as S: its header (of S's stage), then its own keys.
template <class S>
S ParseSummary(const json& value, const std::string& file) {
  const Reader r(value, file, "");
  S s;
  const std::string stage = s.header.stage;
  s.header = record_json::HeaderOf(r, file);
  if (s.header.stage != stage) {
    throw UserError(file + ": key 'stage' is '" + s.header.stage + "' where a summary of stage '" + stage +
                    "' was expected");
  }
  Read(r, &s);
  return s;
}

std::string SummaryFile(const std::string& folder) { return (fs::path(folder) / "summary.json").string(); }

// The summary of `folder` read as S; nothing when the job is not stored. In a job folder
// with a manifest (formats/manifest.h), the summary must be the bytes its job wrote: one
// with a key stripped or a value changed would otherwise read as a result that lacks it
// (compare would call it a regression).
template <class S>
std::optional<S> ReadStored(const std::string& folder) {
  const std::string file = SummaryFile(folder);
  if (!fs::is_regular_file(file)) return std::nullopt;
  Manifest manifest;
  if (ReadManifest(folder, &manifest)) {
    for (const ManifestEntry& entry : manifest.files) {
      if (entry.path != "summary.json") continue;
      Manifest summary_only;
      summary_only.files = {entry};
      const std::string wrong = VerifyManifest(folder, summary_only);
      if (!wrong.empty()) {
        throw UserError(file + ": damaged: " + wrong + " (" + (fs::path(folder) / kManifestFile).string() +
                        "); run the study again to redo the job");
      }
    }
  }
  return ParseSummary<S>(record_json::ParseFile(file, "a stage summary"), file);
}

}  // namespace

SplitScores ScoreSplit(std::vector<TrajectoryRecord> per_trajectory) {
  const auto mean = [](const std::vector<double>& values) -> std::optional<double> {
    if (values.empty()) return std::nullopt;
    double total = 0;
    for (double v : values) total += v;
    return total / static_cast<double>(values.size());
  };
  std::vector<double> means, finals, w2s, cavity, bias, drift, stiffness, speedups;
  int most_leaked = -1;
  for (const TrajectoryRecord& t : per_trajectory) {
    if (t.speedup) speedups.push_back(*t.speedup);
    if (!t.ok()) continue;
    means.push_back(t.mean_sinkhorn);
    finals.push_back(t.final_sinkhorn);
    w2s.push_back(t.final_w2);
    if (!t.containment) continue;
    const TrajectoryRecord::Containment& c = *t.containment;
    most_leaked = std::max(most_leaked, t.leaked);
    if (!std::isnan(c.mean_cavity_outside)) cavity.push_back(c.mean_cavity_outside);
    if (c.resting_samples > 0) bias.push_back(c.resting_bias_z_g), drift.push_back(c.resting_drift);
    if (c.contact_samples > 0) stiffness.push_back(c.resting_stiffness);
  }
  SplitScores s;
  s.trajectories = static_cast<int>(per_trajectory.size());
  s.ok = static_cast<int>(means.size());
  s.mean_sinkhorn = mean(means);
  s.final_sinkhorn = mean(finals);
  s.final_w2 = mean(w2s);
  // Containment (issue 22), where the rollouts had a cup: the most sand any rollout leaked
  // through the wall, and the split's mean cavity share and resting-sand bias.
  if (most_leaked >= 0) {
    s.has_containment = true;
    s.most_leaked = most_leaked;
    s.mean_cavity_outside = mean(cavity);
    s.resting_bias_z_g = mean(bias);
    s.resting_drift = mean(drift);
    s.resting_stiffness = mean(stiffness);
  }
  s.speedup = mean(speedups);
  s.per_trajectory = std::move(per_trajectory);
  return s;
}

const SplitScores* FindSplit(const NamedSplits& splits, const std::string& name) {
  for (const auto& [split, scores] : splits) {
    if (split == name) return &scores;
  }
  return nullptr;
}

const BaselineSummary::Baseline* BaselineSummary::Find(const std::string& name) const {
  for (const auto& [baseline, b] : baselines) {
    if (baseline == name) return &b;
  }
  return nullptr;
}

std::string RenderSummary::Caption(const std::string& key, const std::string& otherwise) const {
  if (captions) {
    for (const auto& [k, sentence] : *captions) {
      if (k == key) return sentence;
    }
  }
  return otherwise;
}

const SummaryHeader& HeaderOf(const StageSummary& summary) {
  return std::visit([](const auto& s) -> const SummaryHeader& { return s.header; }, summary);
}
SummaryHeader& HeaderOf(StageSummary& summary) {
  return std::visit([](auto& s) -> SummaryHeader& { return s.header; }, summary);
}

std::string SummaryJson(const StageSummary& summary) {
  return std::visit([](const auto& s) { return Write(s).dump(1); }, summary);
}

std::optional<SimulateSummary> ReadSimulateSummary(const std::string& folder) {
  return ReadStored<SimulateSummary>(folder);
}
std::optional<DatasetSummary> ReadDatasetSummary(const std::string& folder) {
  return ReadStored<DatasetSummary>(folder);
}
std::optional<TrainSummary> ReadTrainSummary(const std::string& folder) { return ReadStored<TrainSummary>(folder); }
std::optional<EvaluateSummary> ReadEvaluateSummary(const std::string& folder) {
  return ReadStored<EvaluateSummary>(folder);
}
std::optional<BaselineSummary> ReadBaselineSummary(const std::string& folder) {
  return ReadStored<BaselineSummary>(folder);
}
std::optional<PlanSummary> ReadPlanSummary(const std::string& folder) { return ReadStored<PlanSummary>(folder); }
std::optional<ExecuteSummary> ReadExecuteSummary(const std::string& folder) {
  return ReadStored<ExecuteSummary>(folder);
}
std::optional<RenderSummary> ReadRenderSummary(const std::string& folder) { return ReadStored<RenderSummary>(folder); }

std::optional<StageSummary> ReadStageSummary(const std::string& folder) {
  const std::string file = SummaryFile(folder);
  if (!fs::is_regular_file(file)) return std::nullopt;
  const json value = record_json::ParseFile(file, "a stage summary");  // read once, dispatched on its stage
  const std::string stage = record_json::HeaderOf(Reader(value, file, ""), file).stage;
  if (stage == "simulate") return ParseSummary<SimulateSummary>(value, file);
  if (stage == "dataset") return ParseSummary<DatasetSummary>(value, file);
  if (stage == "train") return ParseSummary<TrainSummary>(value, file);
  if (stage == "evaluate") return ParseSummary<EvaluateSummary>(value, file);
  if (stage == "baseline") return ParseSummary<BaselineSummary>(value, file);
  if (stage == "plan") return ParseSummary<PlanSummary>(value, file);
  if (stage == "execute") return ParseSummary<ExecuteSummary>(value, file);
  if (stage == "render") return ParseSummary<RenderSummary>(value, file);
  throw UserError(file + ": key 'stage' is '" + stage +
                  "'; valid: simulate, dataset, train, evaluate, baseline, plan, execute, render");
}

}  // namespace grain
