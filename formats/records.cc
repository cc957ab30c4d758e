#include "formats/records.h"

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"

namespace grain {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

// Typed access to a record's keys: every failure names the file and the key path.
class Reader {
 public:
  Reader(const json& value, std::string file, std::string path)
      : value_(value), file_(std::move(file)), path_(std::move(path)) {}

  Reader At(const std::string& key) const {
    if (!value_.is_object()) Fail("an object");
    if (!value_.contains(key)) {
      throw UserError(file_ + ": key '" + Join(key) +
                      "' is missing (the file is not a record grain writes, or an older one)");
    }
    return Reader(value_.at(key), file_, Join(key));
  }
  bool Has(const std::string& key) const { return value_.is_object() && value_.contains(key); }
  std::string String() const {
    if (!value_.is_string()) Fail("a string");
    return value_.get<std::string>();
  }
  std::string StringOr(const std::string& key, const std::string& otherwise) const {
    return Has(key) ? At(key).String() : otherwise;
  }
  double Number() const {
    if (!value_.is_number()) Fail("a number");
    return value_.get<double>();
  }
  int Int() const {
    if (!value_.is_number_integer()) Fail("an integer");
    return value_.get<int>();
  }
  int IntOr(const std::string& key, int otherwise) const { return Has(key) ? At(key).Int() : otherwise; }
  std::vector<Reader> Items() const {
    if (!value_.is_array()) Fail("an array");
    std::vector<Reader> out;
    for (size_t k = 0; k < value_.size(); ++k)
      out.emplace_back(value_[k], file_, path_ + "[" + std::to_string(k) + "]");
    return out;
  }
  std::vector<std::string> Strings() const {
    std::vector<std::string> out;
    for (const Reader& item : Items()) out.push_back(item.String());
    return out;
  }
  const json& value() const { return value_; }

 private:
  std::string Join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  [[noreturn]] void Fail(const std::string& expected) const {
    throw UserError(file_ + ": key '" + (path_.empty() ? std::string("(top level)") : path_) + "' must be " + expected +
                    ", not " + value_.dump().substr(0, 60));
  }

  const json& value_;
  std::string file_, path_;
};

json ParseFile(const std::string& file, const std::string& what) {
  if (!fs::is_regular_file(file)) throw UserError(file + ": no such file (" + what + ")");
  try {
    return json::parse(ReadWholeFile(file));
  } catch (const json::exception& e) {
    throw UserError(file + ": not valid JSON (" + what + "): " + e.what());
  }
}

// A stored path as written (relative to `out`) and as read: relative paths join `out`; an
// absolute path of schema 1 is kept where it exists, else looked up from its last "store"
// segment under `out` (the study was moved whole).
std::string Relative(const std::string& path, const fs::path& out) {
  if (path.empty()) return path;
  const fs::path relative = fs::path(path).lexically_normal().lexically_relative(out);
  return relative.empty() || *relative.begin() == ".." ? path : relative.string();
}

std::string Resolve(const std::string& path, const fs::path& out) {
  if (path.empty()) return path;
  const fs::path p(path);
  if (p.is_relative()) return (out / p).lexically_normal().string();
  std::error_code error;
  if (fs::exists(p, error)) return path;
  fs::path tail;
  bool found = false;
  for (auto it = p.end(); it != p.begin();) {
    --it;
    tail = tail.empty() ? *it : *it / tail;
    if (*it == "store") {
      found = true;
      break;
    }
  }
  return found ? (out / tail).lexically_normal().string() : path;
}

json ProvenanceObject(const Provenance& p) {
  json out;
  out["version"] = p.version;
  out["commit"] = p.commit;
  out["build_type"] = p.build_type;
  out["cpu"] = p.cpu;
  out["threads"] = p.threads;
  out["seed"] = p.seed;
  out["schema_version"] = p.schema_version;
  out["dependencies"] = json::object();
  for (const auto& [name, version] : p.dependencies) out["dependencies"][name] = version;
  return out;
}

Provenance ProvenanceOf(const Reader& r) {
  Provenance p;
  p.version = r.StringOr("version", "");
  p.commit = r.StringOr("commit", "");
  p.build_type = r.StringOr("build_type", "");
  p.cpu = r.StringOr("cpu", "");
  p.threads = r.IntOr("threads", 0);
  if (r.Has("seed")) {
    const json& seed = r.At("seed").value();
    if (!seed.is_number_unsigned() && !seed.is_number_integer()) r.At("seed").Int();  // names the key
    p.seed = seed.get<unsigned long long>();
  }
  p.schema_version = r.IntOr("schema_version", 0);
  if (r.Has("dependencies")) {
    const Reader deps = r.At("dependencies");
    if (!deps.value().is_object()) deps.Int();  // names the key
    for (const auto& [name, version] : deps.value().items()) p.dependencies[name] = deps.At(name).String();
  }
  return p;
}

}  // namespace

const StageRecord* StudyRecord::Stage(const std::string& name) const {
  for (const StageRecord& stage : stages) {
    if (stage.name == name) return &stage;
  }
  return nullptr;
}

std::string OutFolderOf(const std::string& study_folder) {
  return fs::absolute(fs::path(study_folder) / ".." / "..").lexically_normal().string();
}

std::string StudyRecordJson(const StudyRecord& record, const std::string& out_folder) {
  const fs::path out = fs::absolute(out_folder).lexically_normal();
  json run;
  run["schema"] = kStudyRecordSchema;
  run["study"] = record.study;
  run["config"] = record.config;
  if (!record.study_yaml_hash.empty()) run["study_yaml_hash"] = record.study_yaml_hash;
  run["provenance"] = ProvenanceObject(record.provenance);
  run["stages"] = json::object();
  for (const StageRecord& stage : record.stages) {
    json paths = json::array();
    for (const std::string& path : stage.paths) paths.push_back(Relative(path, out));
    run["stages"][stage.name] = {{"jobs", stage.jobs},     {"skipped", stage.skipped}, {"ok", stage.ok},
                                 {"failed", stage.failed}, {"errors", stage.errors},   {"seconds", stage.seconds},
                                 {"paths", paths}};
  }
  if (record.has_sweep) {
    json models = json::array();
    for (const ModelRecord& m : record.models) {
      json entry = {{"name", m.name},
                    {"axes", m.axes},
                    {"train", Relative(m.train, out)},
                    {"evaluate", Relative(m.evaluate, out)}};
      if (!m.replicate_of.empty()) entry["replicate_of"] = m.replicate_of, entry["replicate"] = m.replicate;
      models.push_back(entry);
    }
    run["sweep"] = {{"mode", record.sweep_mode}, {"axes", record.sweep_axes}, {"models", models}};
    run["baseline"] = Relative(record.baseline, out);
  }
  if (record.has_planning) {
    json plans = json::array();
    for (const PlanEntry& p : record.plans) {
      plans.push_back({{"label", p.label}, {"plan", Relative(p.plan, out)}, {"execute", Relative(p.execute, out)}});
    }
    run["planning"] = {{"dynamics", record.dynamics}, {"plans", plans}};
  }
  return run.dump(1) + "\n";
}

StudyRecord ReadStudyRecord(const std::string& study_folder) {
  const std::string file = (fs::path(study_folder) / "run.json").string();
  if (!fs::is_regular_file(file)) {
    throw UserError(study_folder + ": not a study folder (it has no run.json; grain run writes one)");
  }
  const json value = ParseFile(file, "a study record");
  const Reader r(value, file, "");
  if (!value.is_object()) r.At("study");  // names the problem
  StudyRecord record;
  record.schema = r.IntOr("schema", 1);
  if (record.schema < 1 || record.schema > kStudyRecordSchema) {
    throw UserError(file + ": key 'schema' is " + std::to_string(record.schema) + "; this grain reads schemas 1 to " +
                    std::to_string(kStudyRecordSchema) + " (a newer grain wrote it?)");
  }
  const fs::path out = OutFolderOf(study_folder);
  record.study = r.At("study").String();
  record.config = r.StringOr("config", "");
  record.study_yaml_hash = r.StringOr("study_yaml_hash", "");
  if (r.Has("provenance")) record.provenance = ProvenanceOf(r.At("provenance"));
  const Reader stages = r.At("stages");
  if (!stages.value().is_object()) stages.Int();  // names the key
  for (const auto& [name, unused] : stages.value().items()) {
    const Reader s = stages.At(name);
    StageRecord stage;
    stage.name = name;
    stage.jobs = s.IntOr("jobs", 0);
    stage.skipped = s.IntOr("skipped", 0);
    stage.ok = s.IntOr("ok", 0);
    stage.failed = s.IntOr("failed", 0);
    stage.errors = s.IntOr("errors", 0);
    stage.seconds = s.Has("seconds") ? s.At("seconds").Number() : 0.0;
    for (const std::string& path : s.At("paths").Strings()) stage.paths.push_back(Resolve(path, out));
    record.stages.push_back(std::move(stage));
  }
  if (r.Has("sweep")) {
    record.has_sweep = true;
    const Reader sweep = r.At("sweep");
    record.sweep_mode = sweep.StringOr("mode", "");
    record.sweep_axes = sweep.At("axes").Strings();
    for (const Reader& m : sweep.At("models").Items()) {
      ModelRecord model{m.At("name").String(), m.At("axes").Strings(), Resolve(m.At("train").String(), out),
                        Resolve(m.At("evaluate").String(), out)};
      if (m.Has("replicate_of")) {
        model.replicate_of = m.At("replicate_of").String();
        model.replicate = m.At("replicate").Int();
      }
      record.models.push_back(std::move(model));
    }
    record.baseline = r.Has("baseline") ? Resolve(r.At("baseline").String(), out) : "";
  }
  if (r.Has("planning")) {
    record.has_planning = true;
    const Reader planning = r.At("planning");
    record.dynamics = planning.StringOr("dynamics", "");
    for (const Reader& p : planning.At("plans").Items()) {
      record.plans.push_back(
          {p.At("label").String(), Resolve(p.At("plan").String(), out), Resolve(p.At("execute").String(), out)});
    }
  }
  return record;
}

std::string ProvenanceToJson(const Provenance& provenance) { return ProvenanceObject(provenance).dump(); }

void WriteSummaryHeader(const SummaryHeader& header, json* summary) {
  (*summary)["stage"] = header.stage;
  (*summary)["status"] = ToString(header.status);
  (*summary)["reason"] = header.reason;
}

void WriteProvenance(const Provenance& provenance, json* summary) {
  // Keys in alphabetical order, as the summaries have always had them.
  (*summary)["provenance"] = nlohmann::json::parse(ProvenanceToJson(provenance));
}

namespace {

SummaryHeader HeaderOf(const Reader& r, const std::string& summary_path) {
  SummaryHeader header;
  header.stage = r.At("stage").String();
  const std::string status = r.At("status").String();
  if (!EnumFromString(status, &header.status)) {
    throw UserError(summary_path + ": key 'status' is '" + status + "'; valid: " + EnumChoices<JobStatus>());
  }
  header.reason = r.StringOr("reason", "");
  return header;
}

std::optional<double> NumberOr(const Reader& r, const std::string& key) {
  if (!r.Has(key) || r.At(key).value().is_null()) return std::nullopt;
  return r.At(key).Number();
}

SplitScores ScoresOf(const Reader& r) {
  SplitScores s;
  s.trajectories = r.IntOr("trajectories", 0);
  s.ok = r.IntOr("ok", 0);
  s.mean_sinkhorn = NumberOr(r, "mean_sinkhorn");
  s.most_leaked = NumberOr(r, "most_leaked");
  s.mean_cavity_outside = NumberOr(r, "mean_cavity_outside");
  s.final_sinkhorn = NumberOr(r, "final_sinkhorn");
  s.final_w2 = NumberOr(r, "final_w2");
  return s;
}

std::map<std::string, SplitScores> SplitsOf(const Reader& r) {
  std::map<std::string, SplitScores> splits;
  if (!r.Has("splits")) return splits;
  const Reader all = r.At("splits");
  if (!all.value().is_object()) all.Int();  // names the key
  for (const auto& [split, unused] : all.value().items()) splits[split] = ScoresOf(all.At(split));
  return splits;
}

// The summary of `folder` read as S: its header, then `fill(reader, &summary)` for the
// stage's own keys; nothing when the job is not stored.
template <class S, class Fill>
std::optional<S> ReadStored(const std::string& folder, Fill fill) {
  const std::string file = (fs::path(folder) / "summary.json").string();
  if (!fs::is_regular_file(file)) return std::nullopt;
  const json value = ParseFile(file, "a stage summary");
  const Reader r(value, file, "");
  S s;
  s.header = HeaderOf(r, file);
  fill(r, &s);
  return s;
}

}  // namespace

SummaryHeader ReadSummaryHeader(const std::string& summary_path) {
  const json value = ParseFile(summary_path, "a stage summary");
  return HeaderOf(Reader(value, summary_path, ""), summary_path);
}

std::optional<SimulateSummary> ReadSimulateSummary(const std::string& folder) {
  return ReadStored<SimulateSummary>(folder, [&](const Reader& r, SimulateSummary* s) {
    s->seconds = NumberOr(r, "seconds").value_or(0.0);
    if (r.Has("provenance")) s->threads = r.At("provenance").IntOr("threads", 0);
  });
}

std::optional<TrainSummary> ReadTrainSummary(const std::string& folder) {
  return ReadStored<TrainSummary>(folder, [&](const Reader& r, TrainSummary* s) {
    s->name = r.StringOr("name", "");
    if (r.Has("axes")) s->axes = r.At("axes").Strings();
    if (r.Has("epoch_loss")) {
      for (const Reader& loss : r.At("epoch_loss").Items()) {
        s->epoch_loss.push_back(loss.value().is_null() ? std::nullopt : std::optional<double>(loss.Number()));
      }
    }
    if (r.Has("validation")) {
      for (const Reader& v : r.At("validation").Items())
        s->validation.push_back({v.IntOr("epoch", 0), NumberOr(v, "one_step_loss")});
    }
  });
}

std::optional<RenderSummary> ReadRenderSummary(const std::string& folder) {
  return ReadStored<RenderSummary>(folder, [&](const Reader& r, RenderSummary* s) {
    s->subject = r.StringOr("for", fs::path(folder).filename().string());
    const auto strings = [&](const char* key, const auto& put) {
      if (!r.Has(key)) return;
      const Reader map = r.At(key);
      if (!map.value().is_object()) map.Int();  // names the key
      for (const auto& [name, unused] : map.value().items()) put(name, map.At(name).String());
    };
    strings("images", [&](const std::string& k, const std::string& v) { s->images.emplace_back(k, v); });
    strings("captions", [&](const std::string& k, const std::string& v) { s->captions[k] = v; });
    s->video = r.StringOr("video", "");
  });
}

std::optional<EvaluateSummary> ReadEvaluateSummary(const std::string& folder) {
  return ReadStored<EvaluateSummary>(folder, [&](const Reader& r, EvaluateSummary* s) {
    s->name = r.StringOr("name", "");
    s->splits = SplitsOf(r);
  });
}

std::optional<BaselineSummary> ReadBaselineSummary(const std::string& folder) {
  return ReadStored<BaselineSummary>(folder, [&](const Reader& r, BaselineSummary* s) {
    if (r.Has("baselines")) {
      const Reader all = r.At("baselines");
      if (!all.value().is_object()) all.Int();  // names the key
      for (const auto& [name, unused] : all.value().items()) s->baselines[name] = SplitsOf(all.At(name));
    }
  });
}

std::optional<PlanSummary> ReadPlanSummary(const std::string& folder) {
  return ReadStored<PlanSummary>(folder, [&](const Reader& r, PlanSummary* s) {
    s->target_case = r.Has("case") ? r.At("case").value().dump() : "";
    if (r.Has("seed")) {
      if (!r.At("seed").value().is_number_integer()) r.At("seed").Int();  // names the key
      s->seed = r.At("seed").value().get<uint64_t>();
    }
    s->planner = r.StringOr("planner", "");
    s->sinkhorn_initial_state = NumberOr(r, "sinkhorn_initial_state");
    s->sinkhorn_initial_trajectory = NumberOr(r, "sinkhorn_initial_trajectory");
    s->sinkhorn_optimal = NumberOr(r, "sinkhorn_optimal");
    s->rollouts = r.Has("rollouts") ? static_cast<long long>(r.At("rollouts").Number()) : 0;
    if (r.Has("history")) {
      for (const Reader& h : r.At("history").Items()) {
        s->history.push_back({static_cast<long long>(h.At("rollouts").Number()), NumberOr(h, "best_so_far")});
      }
    }
  });
}

std::optional<ExecuteSummary> ReadExecuteSummary(const std::string& folder) {
  return ReadStored<ExecuteSummary>(folder, [&](const Reader& r, ExecuteSummary* s) {
    s->sinkhorn_executed_optimal = NumberOr(r, "sinkhorn_executed_optimal");
    s->sinkhorn_executed_initial = NumberOr(r, "sinkhorn_executed_initial");
  });
}

void WriteSplitScores(const SplitScores& scores, json* split) {
  const auto number = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  (*split)["trajectories"] = scores.trajectories;
  (*split)["ok"] = scores.ok;
  (*split)["mean_sinkhorn"] = number(scores.mean_sinkhorn);
  (*split)["final_sinkhorn"] = number(scores.final_sinkhorn);
  (*split)["final_w2"] = number(scores.final_w2);
}

}  // namespace grain
