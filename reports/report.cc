#include "reports/report.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/store.h"
#include "formats/summaries.h"
#include "reports/render.h"
#include "reports/report_files.h"

namespace grain {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

std::string Read(const fs::path& path) { return ReadWholeFile(path.string()); }

std::string Escape(const std::string& text) { return EscapeHtml(text); }

// A number as the tables show it; "–" for none (null in a summary: NaN or nullopt here).
std::string Number(double v) {
  if (std::isnan(v)) return "–";
  char text[32];
  std::snprintf(text, sizeof(text), "%.3g", v);
  return text;
}
std::string Number(const std::optional<double>& v) { return v ? Number(*v) : "–"; }
std::string Number(const json& v) { return v.is_number() ? Number(v.get<double>()) : "–"; }
// A number that may be null, as the charts' data hold it.
json Value(double v) { return std::isnan(v) ? json(nullptr) : json(v); }
json Value(const std::optional<double>& v) { return v ? Value(*v) : json(nullptr); }

// A chart: a container div and its Vega-Lite spec, embedded when the page loads.
struct Charts {
  std::string html;
  json specs = json::array();
  std::string Add(const std::string& title, json spec) {
    const std::string id = "chart" + std::to_string(specs.size());
    spec["$schema"] = "https://vega.github.io/schema/vega-lite/v5.json";
    spec["title"] = title;
    specs.push_back({{"id", id}, {"spec", spec}});
    return "<div class=\"chart\" id=\"" + id + "\"></div>\n";
  }
};

std::string Image(const fs::path& path, const std::string& caption) {
  if (!fs::is_regular_file(path)) return "";
  return "<figure><img alt=\"" + Escape(caption) + "\" src=\"data:image/png;base64," + Base64(Read(path)) +
         "\"><figcaption>" + Escape(caption) + "</figcaption></figure>\n";
}

std::string Video(const fs::path& path, const std::string& caption) {
  if (!fs::is_regular_file(path)) return "";
  return "<figure><video controls muted src=\"data:video/mp4;base64," + Base64(Read(path)) + "\"></video><figcaption>" +
         Escape(caption) + "</figcaption></figure>\n";
}

// Paper Table I (Sec. IV-E): S_eps(target, initial state), (target, initial trajectory),
// (target, optimal) mean and std over five seeds, for test cases 1..4.
const double kPaperTable[4][4] = {{3.90e-2, 1.43e-4, 2.09e-6, 0.80e-6},
                                  {3.87e-2, 5.68e-3, 1.16e-6, 0.36e-6},
                                  {3.93e-2, 2.29e-3, 1.88e-4, 0.53e-4},
                                  {3.83e-2, 1.57e-3, 2.69e-6, 0.78e-6}};

std::string MeanStd(const std::vector<double>& values) {
  if (values.empty()) return "–";
  double mean = 0, sq = 0;
  for (double v : values) mean += v / values.size();
  for (double v : values) sq += (v - mean) * (v - mean);
  const double std = values.size() > 1 ? std::sqrt(sq / (values.size() - 1)) : 0.0;
  char text[64];
  std::snprintf(text, sizeof(text), "%.3g ± %.2g", mean, std);
  return text;
}

// Per model: the mean GNS step and MPM frame over the test trajectories, their thread
// counts and the ratio; the coarse MPM's frame beside them.
std::string TimingTable(const json& timing, const BaselineSummary& baselines) {
  std::map<std::string, std::vector<const json*>> by_model;
  std::vector<std::string> order;
  for (const json& t : timing) {
    const std::string model = t["model"].get<std::string>();
    if (!by_model.count(model)) order.push_back(model);
    by_model[model].push_back(&t);
  }
  std::string html =
      "<table class=\"timing\"><tr><th>model</th><th>GNS ms per step</th><th>threads</th><th>MPM ms per "
      "frame</th><th>threads</th><th>MPM ÷ GNS</th></tr>\n";
  for (const std::string& model : order) {
    double gns = 0, mpm = 0;
    for (const json* t : by_model[model]) {
      gns += (*t)["gns_ms_per_step"].get<double>() / by_model[model].size();
      mpm += (*t)["mpm_ms_per_frame"].get<double>() / by_model[model].size();
    }
    const json& first = *by_model[model].front();
    char row[400];
    std::snprintf(row, sizeof(row),
                  "<tr><td>%s</td><td>%.3g</td><td>%d</td><td>%.3g</td><td>%d</td><td>%.3g×%s</td></tr>\n",
                  Escape(model).c_str(), gns, first.value("gns_threads", 0), mpm, first.value("mpm_threads", 0),
                  gns > 0 ? mpm / gns : 0.0,
                  first.value("gns_threads", 0) != first.value("mpm_threads", 0) ? " (different thread counts)" : "");
    html += row;
  }
  html += "</table>\n";
  const BaselineSummary::Baseline* coarse = baselines.Find("mpm_coarse");
  if (coarse && !std::isnan(coarse->seconds_per_frame)) {
    char text[200];
    std::snprintf(text, sizeof(text),
                  "<p>The coarse MPM (twice the grid spacing, %s sand particles) takes %.3g ms per frame.</p>\n",
                  coarse->sand_particles ? Number(static_cast<double>(*coarse->sand_particles)).c_str() : "–",
                  1e3 * coarse->seconds_per_frame);
    html += text;
  }
  return html;
}

// The colours of the figures (reports/render.h), named once for every overlay.
std::string ColourLegend() {
  const auto swatch = [](const std::array<float, 3>& c, const std::string& what) {
    char colour[32];
    std::snprintf(colour, sizeof(colour), "#%02x%02x%02x", static_cast<int>(255 * c[0]), static_cast<int>(255 * c[1]),
                  static_cast<int>(255 * c[2]));
    return "<span class=\"swatch\" style=\"display:inline-block;width:1em;height:1em;background:" +
           std::string(colour) + "\"></span> " + what + " &nbsp; ";
  };
  return "<p class=\"legend\">" +
         swatch(kPredictedColor,
                "orange: a prediction (the GNS rollout, the planned or the "
                "executed final sand)") +
         swatch(kTargetColor, "blue: the truth it is compared with (the MPM's sand, or the plan's target)") +
         swatch(kSandColor, "sand") + swatch(kCupColor, "cup (side-by-side images and videos)") + "</p>\n";
}

// The test split's means of one summary's split record: mean S_eps, final S_eps, W2, and
// how many rollouts of how many were scored.
std::string SplitCells(const SplitScores* split) {
  if (!split) return "<td>–</td><td>–</td><td>–</td><td>– / –</td>";
  return "<td>" + Number(split->mean_sinkhorn) + "</td><td>" + Number(split->final_sinkhorn) + "</td><td>" +
         Number(split->final_w2) + "</td><td>" + Number(static_cast<double>(split->ok)) + " / " +
         Number(static_cast<double>(split->trajectories)) + "</td>";
}

// The mean S_eps of `splits`' split `name`, if it has one.
std::optional<double> MeanSinkhorn(const NamedSplits& splits, const std::string& name) {
  const SplitScores* split = FindSplit(splits, name);
  return split ? split->mean_sinkhorn : std::nullopt;
}

// Every model and every baseline on the test split, and what they say (issue 10): the
// learned simulator is worth something where it beats the cheap predictions.
std::string BaselineTable(const StudyRecord& run, const BaselineSummary& baselines) {
  if (baselines.baselines.empty()) return "";
  std::string html =
      "<h3>Against the baselines (test split)</h3>\n<table class=\"baselines\"><tr><th>prediction</th><th>mean "
      "S_eps per frame</th><th>final S_eps</th><th>final W2 (m)</th><th>rollouts scored</th><th>÷ best of at_rest, "
      "rigid</th></tr>\n";
  double cheapest = 0;
  for (const char* name : {"at_rest", "rigid"}) {
    const BaselineSummary::Baseline* b = baselines.Find(name);
    if (!b) continue;
    const std::optional<double> v = MeanSinkhorn(b->splits, "test");
    if (v && (cheapest == 0 || *v < cheapest)) cheapest = *v;
  }
  const auto ratio = [&](const std::optional<double>& v) {
    if (!v || cheapest <= 0) return std::string("<td>–</td>");
    char text[32];
    std::snprintf(text, sizeof(text), "<td>%.3g</td>", *v / cheapest);
    return std::string(text);
  };
  for (const auto& [name, baseline] : baselines.baselines) {
    html += "<tr><td>baseline " + Escape(name) + "</td>" + SplitCells(FindSplit(baseline.splits, "test")) +
            ratio(MeanSinkhorn(baseline.splits, "test")) + "</tr>\n";
  }
  std::string notes;
  {
    for (const ModelRecord& model : run.models) {
      const std::optional<EvaluateSummary> e = ReadEvaluateSummary(model.evaluate);
      if (!e || !e->evaluated) continue;
      const std::optional<double> test = MeanSinkhorn(e->splits, "test");
      const std::string& name = model.name;
      html += "<tr><td>GNS " + Escape(name) + "</td>" + SplitCells(e->Split("test")) + ratio(test) + "</tr>\n";
      // The base's verdict, on its first replicate (the others are its other training seeds).
      if (model.axes.empty() && model.replicate == 0 && test) {
        const double gns = *test;
        char text[400];
        if (cheapest > 0) {
          std::snprintf(text, sizeof(text),
                        "<p class=\"verdict\">The base model's mean rollout S_eps on test is %.3g: %.3g× the best "
                        "cheap prediction (%.3g); %s.</p>\n",
                        gns, gns / cheapest, cheapest,
                        gns < cheapest ? "the learned simulator beats doing nothing and carrying the sand with the cup"
                                       : "the learned simulator does NOT beat the cheap predictions");
          notes += text;
        }
        // The coarse MPM against the base GNS on every scored split, not only the table's.
        for (const char* split : {"test", "valid"}) {
          const BaselineSummary::Baseline* coarse = baselines.Find("mpm_coarse");
          if (!coarse) continue;
          const std::optional<double> c = MeanSinkhorn(coarse->splits, split);
          const std::optional<double> g = MeanSinkhorn(e->splits, split);
          if (!c || !g || *c >= *g) continue;
          std::snprintf(text, sizeof(text),
                        "<p class=\"verdict\">The coarse MPM (twice the grid spacing) is better than the base GNS on "
                        "the %s split: %.3g against %.3g.</p>\n",
                        split, *c, *g);
          notes += text;
        }
      }
    }
  }
  return html + "</table>\n" + notes;
}

}  // namespace

std::string DefaultWebAssets() {
  if (const char* env = std::getenv("GRAIN_WEB_ASSETS")) return env;
  return GRAIN_DEFAULT_WEB_ASSETS;
}

namespace {

// The chart library (Vega, Vega-Lite, vega-embed), inlined so that the report opens offline.
std::string ChartScripts(const std::string& web_assets) {
  std::string scripts;
  for (const char* file :
       {"vega/build/vega.min.js", "vega-lite/build/vega-lite.min.js", "vega-embed/build/vega-embed.min.js"}) {
    const fs::path path = fs::path(web_assets) / file;
    if (!fs::is_regular_file(path)) {
      throw UserError(path.string() + ": the report's chart library is missing; run scripts/setup.sh");
    }
    scripts += "<script>" + Read(path) + "</script>\n";
  }
  return scripts;
}

// 1. What ran: the study, its provenance and config, and per stage the stored jobs'
// statuses and their own wall times (from the store, not the invocation: run.json says
// what the last run did), so that a second run which does no work writes the same report.
std::string WhatRanSection(const StudyRecord& run, const fs::path& folder) {
  const Provenance& provenance = run.provenance;
  std::string html;
  html += "<h2>1. What ran</h2>\n<p>Study <b>" + Escape(run.study) + "</b>, config " + Escape(run.config) + ".</p>\n";
  html += "<p>grain " + Escape(provenance.version) + ", commit <code>" + Escape(provenance.commit) + "</code>, " +
          Escape(provenance.build_type) + " build; CPU " + Escape(provenance.cpu) + "; threads " +
          std::to_string(provenance.threads) + ".</p>\n";
  html +=
      "<details><summary>Resolved config</summary><pre>" + Escape(Read(folder / "study.yaml")) + "</pre></details>\n";
  html +=
      "<table><tr><th>stage</th><th>jobs</th><th>ok</th><th>failed</th><th>not stored</th><th>compute time "
      "(s, the jobs' own wall times summed)</th></tr>\n";
  std::string failures;
  for (const StageRecord& report : run.stages) {
    const std::string& stage = report.name;
    int ok = 0, failed = 0, missing = 0;
    double seconds = 0;
    bool timed = false;
    for (const std::string& job : report.paths) {
      const fs::path file = fs::path(job) / "summary.json";
      if (!fs::is_regular_file(file)) {
        ++missing;
        continue;
      }
      const SummaryHeader summary = ReadSummaryHeader(file.string());
      const double job_seconds = StoredJobSeconds(job);
      if (std::isfinite(job_seconds)) seconds += job_seconds, timed = true;
      if (summary.status == JobStatus::kFailed) {
        ++failed;
        failures += "<li>" + Escape(stage) + " <code>" + Escape(fs::path(job).filename().string()) +
                    "</code>: " + Escape(summary.reason) + "</li>\n";
      } else {
        ++ok;
      }
    }
    html += "<tr><td>" + Escape(stage) + "</td><td>" + std::to_string(report.jobs) + "</td><td>" + std::to_string(ok) +
            "</td><td>" + std::to_string(failed) + "</td><td>" + std::to_string(missing) + "</td><td>" +
            (timed ? Number(seconds) : std::string("–")) + "</td></tr>\n";
  }
  html += "</table>\n";
  html += failures.empty() ? "<p>No job failed.</p>\n"
                           : "<p>Failed jobs:</p><ul class=\"failures\">\n" + failures + "</ul>\n";
  return html;
}

// What sections 2, 5 and 6 draw, from the models' and the baselines' summaries.
struct SweepData {
  BaselineSummary baselines;      // the baseline stage's (none without a sweep)
  json ablation = json::array();  // per test rollout and axis: mean S_eps; and the baselines' rules
  json loss = json::array(), validation = json::array();       // training curves
  json error = json::array(), error_sinkhorn = json::array();  // test trajectory 0 against step
  json timing = json::array();                                 // GNS step against MPM frame
  json containment = json::array();                            // per model and split: the mean cavity share per step
  json containment_rows = json::array();  // per model and split: leaked, cavity share, resting bias
};

// Containment (issue 22) of one evaluated model: per split, the cavity share of each step
// averaged over the rollouts that have it, and the split's leak and bias figures.
void GatherContainment(const std::string& name, const EvaluateSummary& evaluated, SweepData* d) {
  const std::string contact = evaluated.cup_contact.empty() ? "none" : evaluated.cup_contact;
  const std::string label = contact == "none" ? name : name + " (cup_contact " + contact + ")";
  for (const char* split : {"valid", "test"}) {
    const SplitScores* s = evaluated.Split(split);
    if (!s || !s->has_containment) continue;
    std::vector<double> total;
    std::vector<int> count;
    long long most_sand = 0;
    for (const TrajectoryRecord& t : s->per_trajectory) {
      if (t.sand) most_sand = std::max(most_sand, *t.sand);
      if (!t.containment) continue;
      const std::vector<double>& share = t.containment->cavity_outside;
      if (total.size() < share.size()) total.resize(share.size(), 0), count.resize(share.size(), 0);
      for (size_t k = 0; k < share.size(); ++k) {
        if (!std::isnan(share[k])) total[k] += share[k], ++count[k];
      }
    }
    for (size_t k = 0; k < total.size(); ++k) {
      if (count[k] == 0) continue;
      d->containment.push_back({{"model", label}, {"split", split}, {"step", k + 1}, {"outside", total[k] / count[k]}});
    }
    d->containment_rows.push_back({{"model", label},
                                   {"split", split},
                                   {"most_leaked", s->most_leaked ? json(*s->most_leaked) : json(nullptr)},
                                   {"sand", most_sand > 0 ? json(most_sand) : json(nullptr)},
                                   {"mean_cavity_outside", Value(s->mean_cavity_outside)},
                                   {"resting_bias_z_g", Value(s->resting_bias_z_g)},
                                   {"resting_drift", Value(s->resting_drift)},
                                   {"resting_stiffness", Value(s->resting_stiffness)}});
  }
}

SweepData GatherSweep(const StudyRecord& run) {
  SweepData d;
  json& ablation = d.ablation;
  json& loss = d.loss;
  json& validation = d.validation;
  json& error = d.error;
  json& timing = d.timing;
  json& error_sinkhorn = d.error_sinkhorn;
  if (!run.baseline.empty()) {
    if (std::optional<BaselineSummary> b = ReadBaselineSummary(run.baseline)) d.baselines = std::move(*b);
  }
  {
    for (const ModelRecord& model : run.models) {
      const std::string& name = model.name;
      const std::vector<std::string>& axes = model.axes;
      const std::string axis = axes.empty() ? "base" : axes.front();
      if (const std::optional<TrainSummary> trained = ReadTrainSummary(model.train)) {
        int epoch = 0;
        for (double l : trained->epoch_loss) loss.push_back({{"model", name}, {"epoch", ++epoch}, {"loss", Value(l)}});
        for (const auto& v : trained->validation) {
          validation.push_back({{"model", name}, {"epoch", v.epoch}, {"one_step_loss", Value(v.one_step_loss)}});
        }
      }
      const std::optional<EvaluateSummary> evaluated = ReadEvaluateSummary(model.evaluate);
      if (!evaluated || !evaluated->evaluated) continue;
      GatherContainment(name, *evaluated, &d);
      const SplitScores* test = evaluated->Split("test");
      for (const TrajectoryRecord& t : test ? test->per_trajectory : std::vector<TrajectoryRecord>{}) {
        if (!t.ok()) continue;
        // The base belongs to every axis's box plot.
        const std::vector<std::string> in_axes = axes.empty() ? run.sweep_axes : std::vector<std::string>{axis};
        for (const std::string& a : in_axes) {
          ablation.push_back({{"axis", a},
                              {"model", name},
                              {"base", axes.empty() && model.replicate == 0},
                              {"sinkhorn", Value(t.mean_sinkhorn)}});
        }
        if (t.index == 0) {
          int step = 0;
          for (double m : t.mse) error.push_back({{"model", name}, {"step", ++step}, {"mse", Value(m)}});
          step = 0;
          for (double v : t.sinkhorn)
            error_sinkhorn.push_back({{"model", name}, {"step", ++step}, {"sinkhorn", Value(v)}});
        }
        if (t.mpm_seconds_per_frame) {
          timing.push_back({{"model", name},
                            {"gns_ms_per_step", 1e3 * t.gns_seconds_per_step.value_or(0)},
                            {"mpm_ms_per_frame", 1e3 * *t.mpm_seconds_per_frame},
                            {"gns_threads", evaluated->provenance.threads},
                            {"mpm_threads", evaluated->mpm_threads}});
        }
      }
    }
  }
  // Baseline reference values: the mean over the test rollouts of each one's mean S_eps,
  // drawn as a rule in every axis's group; its first test trajectory in the error charts.
  std::vector<std::string> ablation_axes = run.sweep_axes;
  if (ablation_axes.empty()) ablation_axes.push_back("base");
  for (const auto& [name, baseline] : d.baselines.baselines) {
    const SplitScores* test = FindSplit(baseline.splits, "test");
    if (!test) continue;
    if (!ablation.empty() && test->mean_sinkhorn) {
      for (const std::string& a : ablation_axes) {
        ablation.push_back({{"axis", a}, {"reference", name}, {"reference_sinkhorn", *test->mean_sinkhorn}});
      }
    }
    for (const TrajectoryRecord& t : test->per_trajectory) {
      if (t.index != 0 || !t.ok()) continue;
      int step = 0;
      for (double m : t.mse) error.push_back({{"model", "baseline " + name}, {"step", ++step}, {"mse", Value(m)}});
      step = 0;
      for (double v : t.sinkhorn)
        error_sinkhorn.push_back({{"model", "baseline " + name}, {"step", ++step}, {"sinkhorn", Value(v)}});
    }
  }
  return d;
}

// 2. The ablation (paper Fig. 5): the models against the baselines, and the box plots.
std::string AblationSection(const StudyRecord& run, const SweepData& d, Charts* charts) {
  std::string html;
  html += "<h2>2. Ablation (paper Fig. 5)</h2>\n";
  html += BaselineTable(run, d.baselines);
  if (d.ablation.empty()) {
    html += "<p>No evaluated models.</p>\n";
  } else {
    html +=
        "<p>Mean Sinkhorn divergence over each test rollout, per model, grouped by the axis it varies; the "
        "base model (filled) is in every group. Ticks: median (box) and mean (diamond). Dashed rules: the "
        "baselines' mean over the same test trajectories.</p>\n";
    html += charts->Add(
        "Rollout S_eps per sweep axis",
        {{"data", {{"values", d.ablation}}},
         {"facet", {{"column", {{"field", "axis"}, {"type", "nominal"}}}}},
         {"resolve", {{"scale", {{"x", "independent"}}}}},
         {"spec",
          {{"width", 160},
           {"layer",
            json::array({{{"transform", json::array({{{"filter", "isValid(datum.sinkhorn)"}}})},
                          {"mark", {{"type", "boxplot"}, {"extent", "min-max"}}},
                          {"encoding",
                           {{"x", {{"field", "model"}, {"type", "nominal"}}},
                            {"y", {{"field", "sinkhorn"}, {"type", "quantitative"}, {"scale", {{"type", "log"}}}}},
                            {"color", {{"field", "base"}, {"type", "nominal"}}}}}},
                         {{"transform", json::array({{{"filter", "isValid(datum.sinkhorn)"}}})},
                          {"mark", {{"type", "point"}, {"shape", "diamond"}, {"filled", true}, {"color", "black"}}},
                          {"encoding",
                           {{"x", {{"field", "model"}, {"type", "nominal"}}},
                            {"y", {{"aggregate", "mean"}, {"field", "sinkhorn"}, {"type", "quantitative"}}}}}},
                         {{"transform", json::array({{{"filter", "isValid(datum.reference)"}}})},
                          {"mark", {{"type", "rule"}, {"strokeDash", json::array({6, 4})}}},
                          {"encoding",
                           {{"y", {{"field", "reference_sinkhorn"}, {"type", "quantitative"}}},
                            {"stroke", {{"field", "reference"}, {"type", "nominal"}, {"title", "baseline"}}}}}}})}}}});
  }
  return html;
}

// 2a. Replicates (sweep.replicates): per point and split, the mean and the min-max over its
// training seeds of the mean rollout S_eps, so that a difference between points can be read
// against the seeds' spread.
std::string ReplicatesSection(const StudyRecord& run) {
  std::map<std::string, std::vector<const ModelRecord*>> groups;
  std::vector<std::string> order;
  for (const ModelRecord& model : run.models) {
    if (model.replicate_of.empty()) continue;
    if (!groups.count(model.replicate_of)) order.push_back(model.replicate_of);
    groups[model.replicate_of].push_back(&model);
  }
  if (order.empty()) return "";
  std::string html =
      "<h3>Replicates: each point over its training seeds</h3>\n<p>Mean rollout S_eps per frame, the mean over "
      "the point's replicates (train.seed, seed + 1, ...) and in brackets the lowest and highest; a difference "
      "between two points smaller than these spreads is within the seeds' noise.</p>\n<table "
      "class=\"baselines\"><tr><th>point</th><th>replicates</th><th>test</th><th>valid</th></tr>\n";
  for (const std::string& point : order) {
    html += "<tr><td>" + Escape(point) + "</td><td>" + std::to_string(groups[point].size()) + "</td>";
    for (const char* split : {"test", "valid"}) {
      std::vector<double> values;
      for (const ModelRecord* model : groups[point]) {
        const std::optional<EvaluateSummary> e = ReadEvaluateSummary(model->evaluate);
        const std::optional<double> v = e ? MeanSinkhorn(e->splits, split) : std::nullopt;
        if (!v) continue;
        values.push_back(*v);
      }
      if (values.empty()) {
        html += "<td>–</td>";
        continue;
      }
      double total = 0;
      for (double v : values) total += v;
      html += "<td>" + Number(total / values.size()) + " [" + Number(*std::min_element(values.begin(), values.end())) +
              ", " + Number(*std::max_element(values.begin(), values.end())) + "]</td>";
    }
    html += "</tr>\n";
  }
  return html + "</table>\n";
}

// 2b. Containment (issue 22): whether the model keeps the sand in the cup, with its learned
// dynamics alone unless the row says cup_contact.
std::string ContainmentSection(const SweepData& d, Charts* charts) {
  if (d.containment_rows.empty()) return "";
  std::string html =
      "<h3>Containment: does the sand stay in the cup?</h3>\n<p>Per model and split: the most sand any rollout "
      "moved out of the cup's cavity through its wall (the simulator: none), the share of the sand the simulator "
      "has in the cavity that the rollout has outside it (averaged over the frames), and the one-step error of "
      "the predicted acceleration of sand at rest in the cup over the first 50 frames along the true history "
      "(vertical, in g; negative lets it sink) with how far that bias alone moves a grain in 50 frames, and the "
      "wall's learned stiffness: the change of that acceleration per metre the sand is lowered toward the cup, "
      "per frame^2 (above 0: the model pushes it back). Rows marked cup_contact were rolled out with the contact "
      "constraint; the others with the learned dynamics "
      "alone.</p>\n<table class=\"baselines\"><tr><th>model</th><th>split</th><th>most leaked (of sand)</th><th>mean "
      "share outside the cavity</th><th>resting bias (g)</th><th>its drift in 50 frames (m)</th><th>wall stiffness "
      "(1/frame^2)</th></tr>\n";
  for (const json& row : d.containment_rows) {
    html += "<tr><td>" + Escape(row["model"].get<std::string>()) + "</td><td>" +
            Escape(row["split"].get<std::string>()) + "</td><td>" + Number(row["most_leaked"]) +
            (row["sand"].is_number() ? " / " + Number(row["sand"]) : "") + "</td><td>" +
            Number(row["mean_cavity_outside"]) + "</td><td>" + Number(row["resting_bias_z_g"]) + "</td><td>" +
            Number(row["resting_drift"]) + "</td><td>" + Number(row["resting_stiffness"]) + "</td></tr>\n";
  }
  html += "</table>\n";
  // The simulator's own share is 0 at every step: its line beside the models'.
  json values = d.containment;
  int steps = 0;
  for (const json& v : d.containment) steps = std::max(steps, v["step"].get<int>());
  for (const char* split : {"valid", "test"}) {
    for (int step = 1; step <= steps; step += std::max(1, steps / 60)) {
      values.push_back({{"model", "MPM (truth)"}, {"split", split}, {"step", step}, {"outside", 0}});
    }
  }
  html += charts->Add("Share of the cavity's sand outside it, per step (mean over rollouts)",
                      {{"data", {{"values", values}}},
                       {"facet", {{"column", {{"field", "split"}, {"type", "nominal"}}}}},
                       {"spec",
                        {{"width", 320},
                         {"mark", "line"},
                         {"encoding",
                          {{"x", {{"field", "step"}, {"type", "quantitative"}}},
                           {"y", {{"field", "outside"}, {"type", "quantitative"}}},
                           {"color", {{"field", "model"}, {"type", "nominal"}}}}}}}});
  return html;
}

// 3. Table I (paper Sec. IV-E) per target case, with the MPM-executed columns; the
// planners' convergence goes to `convergence` for section 5.
std::string PlanningSection(const StudyRecord& run, json* convergence) {
  std::string html;
  html += "<h2>3. Planning (paper Table I)</h2>\n";
  // (case, planner) -> column -> values: one row per case and planner.
  std::map<std::pair<std::string, std::string>, std::map<std::string, std::vector<double>>> table;
  {
    for (const PlanEntry& p : run.plans) {
      const std::optional<PlanSummary> plan = ReadPlanSummary(p.plan);
      if (!plan || !plan->header.ok()) continue;
      const std::optional<ExecuteSummary> executed = ReadExecuteSummary(p.execute);
      const std::string& c = plan->target_case;
      const std::pair<std::string, std::string> row{c, plan->planner};
      const auto add = [&](const char* column, const std::optional<double>& value) {
        if (value) table[row][column].push_back(*value);
      };
      if (!std::isnan(plan->sinkhorn_initial_state)) add("sinkhorn_initial_state", plan->sinkhorn_initial_state);
      add("sinkhorn_initial_trajectory", plan->sinkhorn_initial_trajectory);
      add("sinkhorn_optimal", plan->sinkhorn_optimal);
      if (executed) {
        add("executed", executed->sinkhorn_executed_optimal);
        add("executed_initial", executed->sinkhorn_executed_initial);
      }
      // The budget spent: rollout-equivalents (a gradient at its cost), plain rollouts for the
      // sampling planners.
      table[row]["rollouts"].push_back(plan->rollout_equivalents ? *plan->rollout_equivalents
                                                                 : static_cast<double>(plan->rollouts));
      add("J_initial", plan->J_initial);
      add("J_optimal", plan->J_optimal);
      add("seconds", plan->seconds);
      for (const PlanSummary::Step& h : plan->history) {
        convergence->push_back(
            {{"run", plan->planner + " case " + c + " seed " + std::to_string(plan->seed)},
             {"planner", plan->planner},
             {"rollouts", h.rollouts},
             {"rollout_equivalents", h.equivalents ? *h.equivalents : static_cast<double>(h.rollouts)},
             {"seconds", h.seconds},
             {"best_J", h.best_so_far ? json(*h.best_so_far) : json(nullptr)}});
      }
    }
  }
  if (table.empty()) {
    html += "<p>No plans.</p>\n";
  } else {
    html +=
        "<table class=\"table1\"><tr><th>case</th><th>planner</th><th>S(target, initial state)</th><th>S(target, "
        "initial trajectory), predicted</th><th>S(target, initial trajectory), executed in the MPM</th>"
        "<th>S(target, optimal), predicted</th><th>S(target, optimal), executed in the MPM</th>"
        "<th>J initial</th><th>J optimal</th><th>rollout-equivalents per seed (paper: 3,000 rollouts)</th>"
        "<th>seconds per seed</th>"
        "<th>paper: initial state</th><th>paper: initial trajectory</th><th>paper: optimal</th></tr>\n";
    for (const auto& entry : table) {
      const std::string& c = entry.first.first;
      const std::string& planner = entry.first.second;
      const auto& columns = entry.second;  // a lambda may not capture a structured binding in C++17 tools
      const auto get = [&](const char* k) { return columns.count(k) ? columns.at(k) : std::vector<double>{}; };
      const int k = std::atoi(c.c_str());
      std::string paper = "<td>–</td><td>–</td><td>–</td>";
      if (k >= 0 && k < 4) {
        char text[160];
        std::snprintf(text, sizeof(text), "<td>%.3g</td><td>%.3g</td><td>%.3g ± %.2g</td>", kPaperTable[k][0],
                      kPaperTable[k][1], kPaperTable[k][2], kPaperTable[k][3]);
        paper = text;
      }
      const std::vector<double> rollouts = get("rollouts");
      const std::string budget = rollouts.empty() ? "–" : Number(*std::max_element(rollouts.begin(), rollouts.end()));
      html += "<tr><td>" + Escape(c) + "</td><td>" + Escape(planner) + "</td><td>" +
              MeanStd(get("sinkhorn_initial_state")) + "</td><td>" + MeanStd(get("sinkhorn_initial_trajectory")) +
              "</td><td>" + MeanStd(get("executed_initial")) + "</td><td>" + MeanStd(get("sinkhorn_optimal")) +
              "</td><td>" + MeanStd(get("executed")) + "</td><td>" + MeanStd(get("J_initial")) + "</td><td>" +
              MeanStd(get("J_optimal")) + "</td><td>" + budget + "</td><td>" + MeanStd(get("seconds")) + "</td>" +
              paper + "</tr>\n";
    }
    html +=
        "</table>\n<p>Mean ± standard deviation over seeds. \"Predicted\" is the planning dynamics' final sand, "
        "\"executed\" the MPM's when it runs the same cup trajectory (the sim-to-\"real\" gap of a plan made "
        "through the learned model). grain's cases are its targets split, not the paper's four scenes, so the "
        "paper's values are for reference, not comparison.</p>\n";
  }
  return html;
}

// 4. Qualitative figures (paper Fig. 4, 6): the render stage's images and videos.
std::string FiguresSection(const StudyRecord& run) {
  std::string html =
      "<h2>4. Final distributions (paper Fig. 4, 6)</h2>\n" + ColourLegend() + "<div class=\"figures\">\n";
  if (const StageRecord* render = run.Stage("render")) {
    for (const std::string& path : render->paths) {
      const fs::path dir = path;
      const std::optional<RenderSummary> summary = ReadRenderSummary(path);
      if (!summary || !summary->header.ok()) continue;
      // Renders of older grains without "for": the folder's name.
      const std::string what = summary->subject.empty() ? dir.filename().string() : summary->subject;
      if (summary->images) {
        for (const auto& [key, file] : *summary->images)
          html += Image(dir / file, summary->Caption(key, what + ": " + key));
      }
      if (summary->video) {
        html += Video(dir / *summary->video, summary->Caption("video", what + ": test rollout, front view"));
      }
    }
  }
  html += "</div>\n";
  return html;
}

// 5. Training curves, the rollout error against step, the planners' convergence.
std::string CurvesSection(const SweepData& d, const json& convergence, Charts* charts) {
  std::string html = "<h2>5. Training, rollout error, planner convergence</h2>\n";
  const auto line = [&](const std::string& title, const json& values, const char* x, const char* y, const char* color,
                        bool log) {
    if (values.empty()) return std::string("<p>No data for " + title + ".</p>\n");
    json yenc = {{"field", y}, {"type", "quantitative"}};
    if (log) yenc["scale"] = {{"type", "log"}};
    return charts->Add(title, {{"data", {{"values", values}}},
                               {"mark", "line"},
                               {"width", 520},
                               {"encoding",
                                {{"x", {{"field", x}, {"type", "quantitative"}}},
                                 {"y", yenc},
                                 {"color", {{"field", color}, {"type", "nominal"}}}}}});
  };
  html += line("Training loss per epoch", d.loss, "epoch", "loss", "model", true);
  html += line("Validation one-step loss", d.validation, "epoch", "one_step_loss", "model", true);
  html += line("Rollout S_eps against step (test trajectory 0; baselines included)", d.error_sinkhorn, "step",
               "sinkhorn", "model", true);
  html += line(
      "Rollout position MSE against step (test trajectory 0; mpm_coarse has no MSE: its particles are not the "
      "simulator's)",
      d.error, "step", "mse", "model", true);
  html += line("Planner convergence: best J against rollout-equivalents (a gradient at its cost)", convergence,
               "rollout_equivalents", "best_J", "run", true);
  html += line("Planner convergence: best J against seconds", convergence, "seconds", "best_J", "run", true);
  return html;
}

// 6. One GNS step against one MPM frame of the same trajectories (the paper: 20x).
std::string TimingSection(const SweepData& d, Charts* charts) {
  std::string html = "<h2>6. GNS rollout against the MPM</h2>\n";
  if (d.timing.empty()) {
    html += "<p>No timings.</p>\n";
  } else {
    html +=
        "<p>Wall time of one learned step and of one simulated frame (settling included) of the same test "
        "trajectories, so the same particles (sand and cup); the paper reports its GNS 20× faster than its "
        "simulator.</p>\n" +
        TimingTable(d.timing, d.baselines);
    html += charts->Add("ms per frame",
                        {{"data", {{"values", d.timing}}},
                         {"transform", json::array({{{"fold", json::array({"gns_ms_per_step", "mpm_ms_per_frame"})}}})},
                         {"mark", "bar"},
                         {"width", 400},
                         {"encoding",
                          {{"x", {{"field", "model"}, {"type", "nominal"}}},
                           {"xOffset", {{"field", "key"}}},
                           {"y", {{"aggregate", "mean"}, {"field", "value"}, {"type", "quantitative"}}},
                           {"color", {{"field", "key"}, {"type", "nominal"}}}}}});
  }
  return html;
}

// The page: styles, the chart library, the sections, and the script that embeds the charts
// and reports in #status what loaded (the report's test reads it).
std::string Page(const StudyRecord& run, const std::string& scripts, const std::string& body, const Charts& charts) {
  std::string html =
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>grain: " + Escape(run.study) +
      "</title>\n<style>body{font-family:sans-serif;"
      "max-width:1200px;margin:auto;padding:1em}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
      "padding:3px 8px;font-size:90%}img,video{max-width:560px;border:1px solid #ddd}figure{display:inline-block;"
      "margin:4px}.chart{margin:1em 0}</style>\n";
  html +=
      "<script>window.grainErrors=[];window.addEventListener('error',function(e){window.grainErrors.push(String(e."
      "message))});</script>\n";
  html += scripts + "</head><body>\n<h1>grain study report</h1>\n" + body;
  // The specs hold names from the summaries: no "<" may reach the script's text as such.
  std::string specs = charts.specs.dump(-1, ' ', false, json::error_handler_t::replace);
  for (size_t at = specs.find('<'); at != std::string::npos; at = specs.find('<', at + 6))
    specs.replace(at, 1, "\\u003c");
  html += "<pre id=\"status\"></pre>\n<script>\nconst charts=" + specs + ";\n";
  html +=
      R"(Promise.all(charts.map(c=>vegaEmbed('#'+c.id,c.spec,{actions:false,renderer:'svg'}).catch(e=>{window.grainErrors.push(String(e));})))
.then(()=>Promise.all([...document.querySelectorAll('video')].map(v=>new Promise(ok=>{
  if(v.readyState>=1){ok(true);return;}
  v.addEventListener('loadedmetadata',()=>ok(true));v.addEventListener('error',()=>ok(false));setTimeout(()=>ok(false),8000);}))))
.then(videos=>{const imgs=[...document.images];const loaded=imgs.filter(i=>i.complete&&i.naturalWidth>0).length;
const played=videos.filter(x=>x).length;
document.getElementById('status').textContent='charts '+charts.length+' images '+loaded+'/'+imgs.length+' videos '+played+'/'+videos.length+' errors '+window.grainErrors.length+(window.grainErrors.length?': '+window.grainErrors.join('; '):'');});
</script>
</body></html>
)";
  return html;
}

void WriteReport(const std::string& study_folder, const std::string& web_assets) {
  const fs::path folder(study_folder);
  const StudyRecord run = ReadStudyRecord(study_folder);
  // The config shown must be the one whose results these are.
  if (!run.study_yaml_hash.empty() && ContentHash({Read(folder / "study.yaml")}) != run.study_yaml_hash) {
    throw UserError((folder / "study.yaml").string() +
                    ": is not the config run.json's results came from (two runs wrote them); run `grain run` on "
                    "the study again to finish it and write both");
  }
  const std::string scripts = ChartScripts(web_assets);
  const SweepData sweep = GatherSweep(run);
  Charts charts;
  json convergence = json::array();
  std::string body = WhatRanSection(run, folder);
  body += AblationSection(run, sweep, &charts);
  body += ReplicatesSection(run);
  body += ContainmentSection(sweep, &charts);
  body += PlanningSection(run, &convergence);
  body += FiguresSection(run);
  body += CurvesSection(sweep, convergence, &charts);
  body += TimingSection(sweep, &charts);
  WriteFileAtomically((folder / "report.html").string(), Page(run, scripts, body, charts));
}

}  // namespace

void WriteStudyReport(const std::string& study_folder, const std::string& web_assets) {
  try {
    WriteReport(study_folder, web_assets);
  } catch (const json::exception& e) {
    throw UserError(study_folder + ": a summary of the study is not as grain writes it (" + e.what() + ")");
  }
}

}  // namespace grain
