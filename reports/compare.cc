#include "reports/compare.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "common/error.h"
#include "common/yaml_documents.h"
#include "formats/atomic_file.h"
#include "formats/benchmark_results.h"
#include "formats/summaries.h"
#include "reports/report_files.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

// name -> value of every metric a study's summaries hold, and name -> image path.
struct StudyMetrics {
  std::map<std::string, double> values;
  std::map<std::string, std::string> images;
};

StudyMetrics Collect(const std::string& folder) {
  const StudyRecord run = ReadStudyRecord(folder);
  StudyMetrics m;
  const auto put_scores = [&](const std::string& prefix, const SplitScores& scores, bool diverged) {
    if (scores.mean_sinkhorn) m.values[prefix + "/mean_sinkhorn"] = *scores.mean_sinkhorn;
    if (scores.final_sinkhorn) m.values[prefix + "/final_sinkhorn"] = *scores.final_sinkhorn;
    if (scores.final_w2) m.values[prefix + "/final_w2"] = *scores.final_w2;
    // Rollouts that diverged: lower is better too, and a mean over fewer rollouts must not
    // pass for an improvement.
    if (diverged) m.values[prefix + "/diverged"] = scores.trajectories - scores.ok;
    // Containment (issue 22): sand leaked through the cup wall, lower is better.
    if (scores.most_leaked) m.values[prefix + "/most_leaked"] = *scores.most_leaked;
    if (scores.mean_cavity_outside) m.values[prefix + "/mean_cavity_outside"] = *scores.mean_cavity_outside;
  };
  // Replicates (sweep.replicates): per point and split, the mean and the worst over its
  // seeds of the mean rollout S_eps, beside each replicate's own metrics.
  std::map<std::string, std::map<std::string, std::vector<double>>> replicates;  // point -> split -> values
  for (const ModelRecord& model : run.models) {
    const std::optional<EvaluateSummary> e = ReadEvaluateSummary(model.evaluate);
    if (!e) continue;
    for (const auto& [split, scores] : e->splits) {
      put_scores("evaluate/" + model.name + "/" + split, scores, true);
      if (!model.replicate_of.empty() && scores.mean_sinkhorn) {
        replicates[model.replicate_of][split].push_back(*scores.mean_sinkhorn);
      }
    }
  }
  for (const auto& [point, splits] : replicates) {
    for (const auto& [split, values] : splits) {
      if (values.size() < 2) continue;
      double total = 0;
      for (double v : values) total += v;
      const std::string prefix = "replicates/" + point + "/" + split + "/mean_sinkhorn";
      m.values[prefix + "_mean"] = total / values.size();
      m.values[prefix + "_min"] = *std::min_element(values.begin(), values.end());
      m.values[prefix + "_max"] = *std::max_element(values.begin(), values.end());
    }
  }
  // The baselines (issue 10), compared like any metric: a change in one means the data or
  // the simulator changed under the models.
  if (!run.baseline.empty()) {
    if (const std::optional<BaselineSummary> b = ReadBaselineSummary(run.baseline)) {
      for (const auto& [name, baseline] : b->baselines) {
        for (const auto& [split, scores] : baseline.splits) put_scores("baseline/" + name + "/" + split, scores, false);
      }
    }
  }
  for (const PlanEntry& p : run.plans) {
    const std::optional<PlanSummary> plan = ReadPlanSummary(p.plan);
    const std::optional<ExecuteSummary> executed = ReadExecuteSummary(p.execute);
    if (plan && plan->sinkhorn_optimal) m.values["plan/" + p.label + "/sinkhorn_optimal"] = *plan->sinkhorn_optimal;
    if (executed && executed->sinkhorn_executed_optimal) {
      m.values["plan/" + p.label + "/sinkhorn_executed_optimal"] = *executed->sinkhorn_executed_optimal;
    }
  }
  if (const StageRecord* render = run.Stage("render")) {
    for (const std::string& path : render->paths) {
      const std::optional<RenderSummary> r = ReadRenderSummary(path);
      if (!r || !r->images) continue;
      // Renders of older grains without "for": the folder's name.
      const std::string subject = r->subject.empty() ? fs::path(path).filename().string() : r->subject;
      for (const auto& [key, file] : *r->images) {
        // A committed study (results/) keeps its summaries, not its pictures.
        const fs::path image = fs::path(path) / file;
        if (fs::is_regular_file(image)) m.images[subject + ": " + key] = image.string();
      }
    }
  }
  return m;
}

std::string Read(const std::string& path) { return ReadWholeFile(path); }

constexpr double kAbsoluteFloor = 1e-12;

std::string Escape(const std::string& text) { return EscapeHtml(text); }

std::string Format(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

// The page's head: its title, style and the two sides' names.
std::string PageHead(const std::string& base, const std::string& now) {
  return "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>grain compare</title><style>"
         "body{font-family:sans-serif;max-width:1300px;margin:auto}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}.worse{background:#fdd}.better{background:#dfd}"
         "img{max-width:600px;border:1px solid #ddd}</style></head><body>\n<h1>grain: comparison</h1>\n<p>base: " +
         Escape(base) + "<br>new: " + Escape(now) + "</p>\n";
}

// The machine a timing ran on, as its provenance says: CPU, threads and build type ("" when
// the CPU is not recorded: then no verdict).
std::string MachineOf(const Provenance& p) {
  if (p.cpu.empty()) return "";
  return p.cpu + ", " + std::to_string(p.threads) + " threads, " + (p.build_type.empty() ? "?" : p.build_type);
}

// A sample of timing `name`, and the machine it ran on.
void AddSample(StudyTimings* t, const std::string& name, double value, const Provenance& provenance) {
  t->samples[name].push_back(value);
  std::vector<std::string>& machines = t->machines[name];
  const std::string machine = MachineOf(provenance);
  if (std::find(machines.begin(), machines.end(), machine) == machines.end()) machines.push_back(machine);
}

// The machines a timing's samples ran on, for a note.
std::string MachinesOf(const StudyTimings& t, const std::string& name) {
  std::string list;
  if (t.machines.count(name)) {
    for (const std::string& m : t.machines.at(name)) list += (list.empty() ? "" : "; ") + m;
  }
  return list.empty() ? "?" : list;
}

// The timings of both sides compared: a verdict where each side's samples of a timing ran
// on one machine and it is the same, information otherwise.
std::vector<PerfChange> CompareTimings(const StudyTimings& a, const StudyTimings& b, const PerfOptions& perf) {
  std::map<std::string, bool> names;
  for (const auto& [name, unused] : a.samples) names[name] = true;
  for (const auto& [name, unused] : b.samples) names[name] = true;
  std::vector<PerfChange> out;
  for (const auto& entry : names) {
    const std::string& name = entry.first;
    const auto samples = [&name](const StudyTimings& t) {
      return t.samples.count(name) ? t.samples.at(name) : std::vector<double>{};
    };
    PerfChange c = ComparePerf(name, samples(a), samples(b), perf);
    if (c.verdict != PerfVerdict::kOneSideOnly) {
      const std::string machines = "base on " + MachinesOf(a, name) + ", new on " + MachinesOf(b, name);
      const bool same_machine = a.machines.at(name).size() == 1 && a.machines.at(name) == b.machines.at(name) &&
                                !a.machines.at(name).front().empty();
      if (perf.timings_information) {
        c.information = true;
        c.note = "information only (--timings information; " + machines + ")";
      } else if (!same_machine) {
        c.information = true;
        c.note = "measured on different machines (" + machines + ")";
      }
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace

StudyTimings CollectStudyTimings(const std::string& study) {
  const StudyRecord run = ReadStudyRecord(study);
  StudyTimings t;
  if (const StageRecord* simulate = run.Stage("simulate")) {
    for (const std::string& path : simulate->paths) {
      const std::optional<SimulateSummary> s = ReadSimulateSummary(path);
      if (!s || !s->header.ok() || s->frames_recorded <= 0 || !(s->seconds > 0)) continue;
      AddSample(&t, "simulate/seconds_per_frame", s->seconds / static_cast<double>(s->frames_recorded), s->provenance);
    }
  }
  for (const ModelRecord& model : run.models) {
    if (const std::optional<TrainSummary> train = ReadTrainSummary(model.train)) {
      if (train->header.ok() && train->steps > 0 && train->seconds > 0) {
        AddSample(&t, "train/seconds_per_step", train->seconds / train->steps, train->provenance);
      }
    }
    const std::optional<EvaluateSummary> e = ReadEvaluateSummary(model.evaluate);
    if (!e || !e->evaluated) continue;
    for (const auto& [split, scores] : e->splits) {
      for (const TrajectoryRecord& r : scores.per_trajectory) {
        if (!r.ok() || !r.gns_seconds_per_step || !(*r.gns_seconds_per_step > 0)) continue;
        AddSample(&t, "evaluate/" + model.name + "/gns_seconds_per_step", *r.gns_seconds_per_step, e->provenance);
      }
    }
  }
  for (const PlanEntry& p : run.plans) {
    const std::optional<PlanSummary> plan = ReadPlanSummary(p.plan);
    if (!plan || !plan->planned || plan->rollouts <= 0 || !(plan->seconds > 0)) continue;
    AddSample(&t, "plan/seconds_per_rollout", plan->seconds / static_cast<double>(plan->rollouts), plan->provenance);
  }
  return t;
}

double ToleranceOf(const std::string& name, const std::map<std::string, double>& tolerances) {
  size_t best = 0;
  double tolerance = tolerances.count("default") ? tolerances.at("default") : 0.10;
  for (auto& [key, value] : tolerances) {
    if (key == "default" || key.empty() || key.size() <= best) continue;
    // Whole '/'-separated segments only: "evaluate/K=1" covers "evaluate/K=1/test/..." but
    // not "evaluate/K=10/...".
    const bool segments = name.compare(0, key.size(), key) == 0 &&
                          (name.size() == key.size() || name[key.size()] == '/' || key.back() == '/');
    if (segments) {
      best = key.size();
      tolerance = value;
    }
  }
  return tolerance;
}

std::map<std::string, double> ReadTolerances(const std::string& path) {
  RequireReadableFile(path, "a --tolerance file (YAML: metric name or prefix -> relative tolerance)");
  const std::string text = ReadWholeFile(path);
  if (const int documents = CountYamlDocuments(text); documents > 1) {
    throw UserError(path + ": holds " + std::to_string(documents) +
                    " YAML documents (separated by ---); the tolerances are one document");
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw UserError(path + ":" + std::to_string(e.mark.line + 1) + ": cannot read the tolerances: " + e.msg);
  }
  if (!root.IsMap())
    throw UserError(path + ": tolerances must be a mapping of metric name (or prefix) -> relative tolerance");
  std::map<std::string, double> out;
  for (const auto& entry : root) {
    if (!entry.first.IsScalar()) throw UserError(path + ": a tolerance's key must be a metric name or prefix");
    const std::string key = entry.first.as<std::string>();
    double value = 0;
    if (!entry.second.IsScalar() || !YAML::convert<double>::decode(entry.second, value) || !(value >= 0) ||
        !std::isfinite(value)) {
      throw UserError(path + ": tolerance of '" + key +
                      "' must be a finite number >= 0 (a relative change, 0.1 = 10 %)");
    }
    if (!out.emplace(key, value).second) throw UserError(path + ": key '" + key + "' is given twice");
  }
  return out;
}

namespace {

// A tolerance key that covers no metric of either study is a typo: the tolerance it meant to
// set would silently stay the default.
void RequireTolerancesCoverMetrics(const std::map<std::string, double>& tolerances, const StudyMetrics& a,
                                   const StudyMetrics& b, const std::string& file) {
  for (const auto& [key, value] : tolerances) {
    if (key == "default") continue;
    bool covers = false;
    std::string closest;
    size_t closest_common = 0;
    for (const StudyMetrics* m : {&a, &b}) {
      for (const auto& [name, unused] : m->values) {
        std::map<std::string, double> one = {{key, 0.0}};
        if (ToleranceOf(name, one) == 0.0 && !key.empty()) covers = true;
        size_t common = 0;
        while (common < key.size() && common < name.size() && key[common] == name[common]) ++common;
        if (common > closest_common) closest_common = common, closest = name;
      }
    }
    if (!covers) {
      throw UserError(file + ": key '" + key + "' covers no metric of either study (valid: 'default', a metric " +
                      "name or its leading '/'-separated segments" +
                      (closest.empty() ? std::string(")") : "; the closest metric is '" + closest + "')"));
    }
  }
}

}  // namespace

Comparison CompareStudies(const std::string& base, const std::string& now,
                          const std::map<std::string, double>& tolerances, const std::string& out,
                          const std::string& tolerance_file, const PerfOptions& perf) {
  StudyMetrics a, b;
  Comparison comparison;
  try {
    a = Collect(base);
    b = Collect(now);
    comparison.timings = CompareTimings(CollectStudyTimings(base), CollectStudyTimings(now), perf);
  } catch (const nlohmann::json::exception& e) {
    throw UserError("a summary of " + base + " or " + now + " is not as grain writes it (" + e.what() + ")");
  }
  for (const PerfChange& c : comparison.timings) {
    if (!c.information && c.verdict == PerfVerdict::kSlower) comparison.slower.push_back(c.name);
  }
  for (const auto& [folder, metrics] : {std::pair{&base, &a}, std::pair{&now, &b}}) {
    if (metrics->values.empty()) {
      throw UserError(*folder + ": the study has no metrics to compare (no evaluated model or plan summaries found)");
    }
  }
  RequireTolerancesCoverMetrics(tolerances, a, b, tolerance_file);
  std::map<std::string, bool> names;
  for (auto& [name, v] : a.values) names[name] = true;
  for (auto& [name, v] : b.values) names[name] = true;
  for (auto& [name, unused] : names) {
    MetricChange change;
    change.name = name;
    change.tolerance = ToleranceOf(name, tolerances);
    const bool in_a = a.values.count(name), in_b = b.values.count(name);
    change.missing = !(in_a && in_b);
    if (in_a) change.base = a.values.at(name);
    if (in_b) change.now = b.values.at(name);
    if (!change.missing) {
      const double difference = change.now - change.base;
      change.relative = difference == 0 ? 0.0 : difference / std::max(std::abs(change.base), kAbsoluteFloor);
      // Worse beyond the tolerance, and beyond an absolute floor (a base of 0 stays 0).
      change.worse = difference > std::max(change.tolerance * std::abs(change.base), kAbsoluteFloor);
    } else {
      change.worse = in_a && !in_b;  // a metric the new study lost (its job failed)
    }
    if (change.worse) comparison.regressions.push_back(name);
    comparison.metrics.push_back(change);
  }
  // The page.
  std::string html = PageHead(base, now);
  html +=
      "<p>" + std::to_string(comparison.regressions.size()) + " regression(s), " +
      std::to_string(comparison.slower.size()) +
      " timing(s) slower. Lower is better for every metric.</p>\n<table><tr><th>metric</th><th>base</th><th>new</th>"
      "<th>change</th><th>direction</th><th>tolerance</th><th>verdict</th></tr>\n";
  for (const MetricChange& c : comparison.metrics) {
    html += std::string("<tr class=\"") + (c.worse ? "worse" : (c.relative < 0 ? "better" : "")) + "\"><td>" +
            Escape(c.name) + "</td><td>" + Format("%.4g", c.base) + "</td><td>" + Format("%.4g", c.now) + "</td><td>" +
            Format("%+.1f %%", 100 * c.relative) + "</td><td>" +
            (c.missing        ? "missing"
             : c.relative > 0 ? "worse"
             : c.relative < 0 ? "better"
                              : "same") +
            "</td><td>" + Format("%.0f %%", 100 * c.tolerance) + "</td><td>" + (c.worse ? "REGRESSION" : "ok") +
            "</td></tr>\n";
  }
  html += "</table>\n";
  html += PerfSectionHtml("Timings (seconds)", comparison.timings, "s", perf);
  html += "<h2>Images</h2>\n";
  for (auto& [key, path] : a.images) {
    html += "<h3>" + Escape(key) + "</h3><p>base <img src=\"data:image/png;base64," + Base64(Read(path)) + "\"> ";
    if (b.images.count(key)) html += "new <img src=\"data:image/png;base64," + Base64(Read(b.images.at(key))) + "\">";
    html += "</p>\n";
  }
  html += "</body></html>\n";
  fs::create_directories(out);
  const std::string target = (fs::path(out) / "compare.html").string();
  WriteFileAtomically(target, html);

  return comparison;
}

Comparison CompareBenchmarks(const std::string& base, const std::string& now, const std::string& out,
                             const PerfOptions& perf) {
  const BenchmarkResults a = ReadBenchmarkResults(base), b = ReadBenchmarkResults(now);
  std::map<std::string, bool> names;
  for (const auto& [name, unused] : a.series) names[name] = true;
  for (const auto& [name, unused] : b.series) names[name] = true;
  Comparison comparison;
  for (const auto& entry : names) {
    const std::string& name = entry.first;
    const auto samples = [&name, &perf](const BenchmarkResults& r) {
      const auto found = r.series.find(name);
      if (found == r.series.end()) return std::vector<double>{};
      return perf.cpu_time ? found->second.cpu_ns : found->second.real_ns;
    };
    // A benchmark on other thread counts is another benchmark (Google Benchmark's names
    // carry /threads:N only where the count is registered with it).
    const auto base_series = a.series.find(name), now_series = b.series.find(name);
    if (base_series != a.series.end() && now_series != b.series.end() &&
        base_series->second.threads != now_series->second.threads) {
      throw UserError(now + ": benchmark '" + name + "' ran on " + std::to_string(now_series->second.threads) +
                      " threads, and on " + std::to_string(base_series->second.threads) + " in " + base +
                      ": not one benchmark; run both on the same thread count");
    }
    PerfChange c = ComparePerf(name, samples(a), samples(b), perf);
    const auto error_of = [&name](const BenchmarkResults& r) {
      const auto found = r.series.find(name);
      return found == r.series.end() ? std::string() : found->second.error;
    };
    const std::string base_error = error_of(a), now_error = error_of(b);
    if (!base_error.empty() || !now_error.empty()) {
      c.note.clear();
      if (!base_error.empty()) c.note = "failed in the base results: " + base_error;
      if (!now_error.empty()) {
        c.note += std::string(c.note.empty() ? "" : "; ") + "failed in the new results: " + now_error;
        c.verdict = PerfVerdict::kFailed;
        if (base_error.empty()) comparison.failed.push_back(name);
      }
    }
    if (c.verdict == PerfVerdict::kSlower) comparison.slower.push_back(name);
    comparison.timings.push_back(c);
  }
  std::string html = PageHead(base, now);
  const auto context = [](const BenchmarkResults& r) {
    std::string text = std::to_string(r.files.size()) + " file(s)";
    for (const std::string& h : r.hosts) text += ", host " + h;
    for (const std::string& e : r.executables) text += ", " + e;
    return Escape(text);
  };
  html += "<p>base: " + context(a) + "<br>new: " + context(b) + "</p>\n<p>" + std::to_string(comparison.slower.size()) +
          " of " + std::to_string(comparison.timings.size()) + " benchmark(s) slower, " +
          std::to_string(comparison.failed.size()) + " failed; " + (perf.cpu_time ? "CPU" : "wall") +
          " time per iteration.</p>\n";
  html += PerfSectionHtml("Benchmarks", comparison.timings, "ns", perf);
  html += "</body></html>\n";
  fs::create_directories(out);
  WriteFileAtomically((fs::path(out) / "compare.html").string(), html);
  return comparison;
}

}  // namespace grain
