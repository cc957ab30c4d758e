#include "runner/pipeline/render_stages.h"

#include <chrono>
#include <filesystem>
#include <functional>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "formats/npy.h"
#include "models/gns/evaluate.h"
#include "reports/render.h"
#include "runner/pipeline/provenance.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

constexpr int kRenderVersion = 3;

nlohmann::ordered_json Failed(const std::string& reason) {
  nlohmann::ordered_json summary;
  WriteSummaryHeader({"render", JobStatus::kFailed, reason}, &summary);
  return summary;
}

std::string RenderEvaluation(const std::string& evaluate_folder, const std::string& dataset,
                             const std::string& folder) {
  const auto evaluated = nlohmann::json::parse(ReadWholeFile((fs::path(evaluate_folder) / "summary.json").string()));
  if (evaluated.is_null() || evaluated.value("status", "") != "ok") {
    return Failed("nothing to draw: the evaluation " + (evaluated.is_null()
                                                            ? std::string("has no summary")
                                                            : "failed: " + evaluated.value("reason", std::string())))
        .dump(1);
  }
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Trajectory> rollouts = ReadSplit((fs::path(evaluate_folder) / "rollouts_test.h5").string());
  const std::vector<Trajectory> truths = ReadSplit((fs::path(dataset) / "test.h5").string());
  nlohmann::ordered_json summary;
  WriteSummaryHeader({"render", JobStatus::kOk, ""}, &summary);
  summary["images"] = nlohmann::json::object();
  if (rollouts.empty() || truths.empty()) return Failed("the test split is empty").dump(1);
  const Trajectory& rollout = rollouts.front();
  const Trajectory& truth = truths.front();
  if (rollout.position.empty() || rollout.position.size() > truth.position.size()) {
    return Failed("the first test rollout has no frames to draw").dump(1);
  }
  const RenderOptions options;
  const int last = static_cast<int>(rollout.position.size()) - 1;
  const Positionsd predicted = SandOf(rollout.position[last], rollout.particle_type);
  const Positionsd actual = SandOf(truth.position[last], truth.particle_type);
  for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
    const std::string file = std::string("test0_overlay_") + name + ".png";
    WritePng((fs::path(folder) / file).string(), RenderOverlay(predicted, actual, view, options));
    summary["images"][std::string("overlay_") + name] = file;
  }
  WritePng(
      (fs::path(folder) / "test0_side_by_side_front.png").string(),
      SideBySide(RenderFrame(rollout, last, View::kFront, options), RenderFrame(truth, last, View::kFront, options)));
  summary["images"]["side_by_side_front"] = "test0_side_by_side_front.png";
  try {
    WriteVideo((fs::path(folder) / "test0_rollout_front.mp4").string(), rollout, View::kFront, options);
    summary["video"] = "test0_rollout_front.mp4";
  } catch (const UserError& e) {
    summary["video_error"] = e.what();  // the images stand without it
  }
  summary["frame"] = last;
  summary["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  WriteProvenance(CurrentProvenance(ThreadCount(), 0), &summary);
  return summary.dump(1);
}

std::string RenderPlan(const std::string& execute_folder, const std::string& folder) {
  const auto executed = nlohmann::json::parse(ReadWholeFile((fs::path(execute_folder) / "summary.json").string()));
  const std::string plan_folder = executed.value("plan", std::string());
  if (!fs::exists(fs::path(plan_folder) / "target.npy") || !fs::exists(fs::path(plan_folder) / "final_optimal.npy")) {
    return Failed("the plan has no final sand to draw").dump(1);
  }
  const Positionsd target = ReadPositions((fs::path(plan_folder) / "target.npy").string());
  const Positionsd planned = ReadPositions((fs::path(plan_folder) / "final_optimal.npy").string());
  nlohmann::ordered_json summary;
  WriteSummaryHeader({"render", JobStatus::kOk, ""}, &summary);
  summary["images"] = nlohmann::json::object();
  const RenderOptions options;
  for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
    const std::string file = std::string("predicted_vs_target_") + name + ".png";
    WritePng((fs::path(folder) / file).string(), RenderOverlay(planned, target, view, options));
    summary["images"][std::string("predicted_") + name] = file;
  }
  if (fs::exists(fs::path(execute_folder) / "final_executed.npy")) {
    const Positionsd real = ReadPositions((fs::path(execute_folder) / "final_executed.npy").string());
    for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
      const std::string file = std::string("executed_vs_target_") + name + ".png";
      WritePng((fs::path(folder) / file).string(), RenderOverlay(real, target, view, options));
      summary["images"][std::string("executed_") + name] = file;
    }
  }
  WriteProvenance(CurrentProvenance(ThreadCount(), 0), &summary);
  return summary.dump(1);
}

}  // namespace

namespace {

// What each image shows, as a sentence with its colours named (reports/render.h: the
// target in blue, a prediction in orange).
nlohmann::ordered_json Captions(const std::string& kind, const std::string& name,
                                const nlohmann::ordered_json& summary) {
  nlohmann::ordered_json captions;
  if (kind == "evaluate") {
    const std::string frame = summary.contains("frame") ? std::to_string(summary["frame"].get<int>()) : "last";
    for (const char* view : {"front", "top"}) {
      captions[std::string("overlay_") + view] = name + ": frame " + frame + " (the last) of test trajectory 0, " +
                                                 view + " view; orange: the GNS rollout, blue: the MPM's sand.";
    }
    captions["side_by_side_front"] =
        name + ": frame " + frame +
        " of test trajectory 0, front view; left the GNS rollout, right the MPM (sand and cup).";
    captions["video"] = name + ": the GNS rollout of test trajectory 0, front view.";
  } else {
    for (const char* view : {"front", "top"}) {
      captions[std::string("predicted_") + view] =
          name + ": final sand, " + view +
          " view; orange: as the planning dynamics predict it under the optimal "
          "trajectory, blue: the target.";
      captions[std::string("executed_") + view] =
          name + ": final sand, " + view + " view; orange: the MPM executing the optimal trajectory, blue: the target.";
    }
  }
  return captions;
}

// A render job of `from`'s output drawn by `draw`, its label in the summary.
StageJob RenderJob(const std::string& kind, const StageJob& from, double seconds,
                   std::function<std::string(const std::string&)> draw) {
  StageJob job;
  job.stage = Stage::kRender;
  job.hash =
      ContentHash({"render " + kind, from.hash, std::to_string(kStoreSchemaVersion), std::to_string(kRenderVersion)});
  job.label = (kind == "evaluate" ? "model " : "plan ") + from.label;
  job.estimate_seconds = seconds;
  const std::string label = job.label;
  const std::string name = from.label;
  job.run = [kind, name, label, draw](const std::string& folder) {
    auto summary = nlohmann::ordered_json::parse(draw(folder));
    summary["for"] = label;
    if (summary.value("status", "") == "ok") summary["captions"] = Captions(kind, name, summary);
    return summary.dump(1);
  };
  return job;
}

}  // namespace

std::vector<StageJob> RenderJobs(const std::vector<StageJob>& evaluate, const std::vector<StageJob>& execute,
                                 const std::string& dataset_folder, const Store& store) {
  std::vector<StageJob> jobs;
  for (const StageJob& e : evaluate) {
    const std::string input = JobFolder(store, e);
    jobs.push_back(RenderJob(
        "evaluate", e, 3, [=](const std::string& folder) { return RenderEvaluation(input, dataset_folder, folder); }));
  }
  for (const StageJob& x : execute) {
    const std::string input = JobFolder(store, x);
    jobs.push_back(RenderJob("plan", x, 1, [=](const std::string& folder) { return RenderPlan(input, folder); }));
  }
  return jobs;
}

}  // namespace grain
