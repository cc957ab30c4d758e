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

}  // namespace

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
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw UserError(path + ": " + (fs::exists(path, error) ? "not a file" : "no such file") +
                    " (--tolerance takes a YAML file of metric name or prefix -> relative tolerance)");
  }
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
                          const std::string& tolerance_file) {
  StudyMetrics a, b;
  try {
    a = Collect(base);
    b = Collect(now);
  } catch (const nlohmann::json::exception& e) {
    throw UserError("a summary of " + base + " or " + now + " is not as grain writes it (" + e.what() + ")");
  }
  for (const auto& [folder, metrics] : {std::pair{&base, &a}, std::pair{&now, &b}}) {
    if (metrics->values.empty()) {
      throw UserError(*folder + ": the study has no metrics to compare (no evaluated model or plan summaries found)");
    }
  }
  RequireTolerancesCoverMetrics(tolerances, a, b, tolerance_file);
  Comparison comparison;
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
  std::string html =
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>grain compare</title><style>"
      "body{font-family:sans-serif;max-width:1300px;margin:auto}table{border-collapse:collapse}"
      "td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}.worse{background:#fdd}.better{background:#dfd}"
      "img{max-width:600px;border:1px solid #ddd}</style></head><body>\n<h1>grain: comparison</h1>\n";
  html += "<p>base: " + Escape(base) + "<br>new: " + Escape(now) + "</p>\n<p>" +
          std::to_string(comparison.regressions.size()) +
          " regression(s). Lower is better for every metric.</p>\n<table><tr><th>metric</th><th>base</th><th>new</th>"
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
  html += "</table>\n<h2>Images</h2>\n";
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

}  // namespace grain
