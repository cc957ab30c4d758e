#include "formats/records.h"

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/json_reader.h"
#include "formats/store.h"

namespace grain {
namespace {

namespace fs = std::filesystem;
using record_json::json;
using record_json::ParseFile;
using record_json::ProvenanceObject;
using record_json::ProvenanceOf;
using record_json::Reader;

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

// As Resolve, for a record read from `file`: a path names a job folder in the out folder's
// store (schema 2: relative, under store/; schema 1: absolute, with a "store" segment), so
// one that leaves it (../../etc, /etc) is refused by its key rather than read.
std::string ResolveJob(const std::string& path, const fs::path& out, int schema, const std::string& file,
                       const std::string& key) {
  if (path.empty()) return path;
  const fs::path p = fs::path(path).lexically_normal();
  const std::string resolved = Resolve(path, out);
  const fs::path inside = fs::path(resolved).lexically_relative(out / "store");
  const bool in_store = !inside.empty() && *inside.begin() != ".." && *inside.begin() != ".";
  bool legacy = false;
  if (schema == 1 && p.is_absolute()) {
    for (const fs::path& part : p) legacy = legacy || part == "store";
  }
  if (in_store || legacy) return resolved;
  throw UserError(file + ": key '" + key + "' is " + path +
                  ", which is not a job folder of the out folder's store (valid: store/<stage>/<hash>)");
}

}  // namespace

namespace record_json {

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
  if (p.schema_version < 0 || p.schema_version > kStoreSchemaVersion) {
    r.At("schema_version")
        .Fail("a store schema from 0 to " + std::to_string(kStoreSchemaVersion) + " (a newer grain wrote it?)");
  }
  if (r.Has("dependencies")) {
    const Reader deps = r.At("dependencies");
    if (!deps.value().is_object()) deps.Int();  // names the key
    for (const auto& [name, version] : deps.value().items()) p.dependencies[name] = deps.At(name).String();
  }
  return p;
}

}  // namespace record_json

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
    for (const std::string& path : s.At("paths").Strings()) {
      stage.paths.push_back(ResolveJob(path, out, record.schema, file, "stages." + name + ".paths"));
    }
    record.stages.push_back(std::move(stage));
  }
  if (r.Has("sweep")) {
    record.has_sweep = true;
    const Reader sweep = r.At("sweep");
    record.sweep_mode = sweep.StringOr("mode", "");
    record.sweep_axes = sweep.At("axes").Strings();
    for (const Reader& m : sweep.At("models").Items()) {
      ModelRecord model{m.At("name").String(), m.At("axes").Strings(),
                        ResolveJob(m.At("train").String(), out, record.schema, file, "sweep.models.train"),
                        ResolveJob(m.At("evaluate").String(), out, record.schema, file, "sweep.models.evaluate")};
      if (m.Has("replicate_of")) {
        model.replicate_of = m.At("replicate_of").String();
        model.replicate = m.At("replicate").Int();
      }
      record.models.push_back(std::move(model));
    }
    record.baseline =
        r.Has("baseline") ? ResolveJob(r.At("baseline").String(), out, record.schema, file, "baseline") : "";
  }
  if (r.Has("planning")) {
    record.has_planning = true;
    const Reader planning = r.At("planning");
    record.dynamics = planning.StringOr("dynamics", "");
    for (const Reader& p : planning.At("plans").Items()) {
      record.plans.push_back(
          {p.At("label").String(), ResolveJob(p.At("plan").String(), out, record.schema, file, "planning.plans.plan"),
           ResolveJob(p.At("execute").String(), out, record.schema, file, "planning.plans.execute")});
    }
  }
  return record;
}

std::string ProvenanceToJson(const Provenance& provenance) { return ProvenanceObject(provenance).dump(); }

namespace record_json {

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

}  // namespace record_json

SummaryHeader ReadSummaryHeader(const std::string& summary_path) {
  const json value = ParseFile(summary_path, "a stage summary");
  return record_json::HeaderOf(Reader(value, summary_path, ""), summary_path);
}

}  // namespace grain
