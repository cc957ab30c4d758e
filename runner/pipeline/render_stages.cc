#include "runner/pipeline/render_stages.h"

#include <chrono>
#include <filesystem>
#include <functional>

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

RenderSummary Failed(const std::string& reason) {
  RenderSummary summary;
  summary.header = {"render", JobStatus::kFailed, reason};
  return summary;
}

RenderSummary RenderEvaluation(const std::string& evaluate_folder, const std::string& dataset,
                               const std::string& folder) {
  const std::optional<EvaluateSummary> evaluated = ReadEvaluateSummary(evaluate_folder);
  if (!evaluated) throw UserError(evaluate_folder + ": the evaluation this render draws is not stored");
  if (!evaluated->header.ok()) return Failed("nothing to draw: the evaluation failed: " + evaluated->header.reason);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Trajectory> rollouts = ReadSplit((fs::path(evaluate_folder) / "rollouts_test.h5").string());
  const std::vector<Trajectory> truths = ReadDatasetSplit(dataset, "test");
  RenderSummary summary;
  summary.images.emplace();
  if (rollouts.empty() || truths.empty()) return Failed("the test split is empty");
  const Trajectory& rollout = rollouts.front();
  const Trajectory& truth = truths.front();
  if (rollout.position.empty() || rollout.position.size() > truth.position.size()) {
    return Failed("the first test rollout has no frames to draw");
  }
  const RenderOptions options;
  const int last = static_cast<int>(rollout.position.size()) - 1;
  const Positionsd predicted = SandOf(rollout.position[last], rollout.particle_type);
  const Positionsd actual = SandOf(truth.position[last], truth.particle_type);
  for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
    const std::string file = std::string("test0_overlay_") + name + ".png";
    WritePng((fs::path(folder) / file).string(), RenderOverlay(predicted, actual, view, options));
    summary.images->emplace_back(std::string("overlay_") + name, file);
  }
  WritePng(
      (fs::path(folder) / "test0_side_by_side_front.png").string(),
      SideBySide(RenderFrame(rollout, last, View::kFront, options), RenderFrame(truth, last, View::kFront, options)));
  summary.images->emplace_back("side_by_side_front", "test0_side_by_side_front.png");
  try {
    WriteVideo((fs::path(folder) / "test0_rollout_front.mp4").string(), rollout, View::kFront, options);
    summary.video = "test0_rollout_front.mp4";
  } catch (const UserError& e) {
    summary.video_error = e.what();  // the images stand without it
  }
  summary.frame = last;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.provenance = CurrentProvenance(ThreadCount(), 0);
  return summary;
}

RenderSummary RenderPlan(const std::string& execute_folder, const std::string& folder) {
  const std::optional<ExecuteSummary> executed = ReadExecuteSummary(execute_folder);
  if (!executed) throw UserError(execute_folder + ": the execution this render draws is not stored");
  const std::string& plan_folder = executed->plan;
  if (!fs::exists(fs::path(plan_folder) / "target.npy") || !fs::exists(fs::path(plan_folder) / "final_optimal.npy")) {
    return Failed("the plan has no final sand to draw");
  }
  const Positionsd target = ReadPositions((fs::path(plan_folder) / "target.npy").string());
  const Positionsd planned = ReadPositions((fs::path(plan_folder) / "final_optimal.npy").string());
  RenderSummary summary;
  summary.images.emplace();
  const RenderOptions options;
  for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
    const std::string file = std::string("predicted_vs_target_") + name + ".png";
    WritePng((fs::path(folder) / file).string(), RenderOverlay(planned, target, view, options));
    summary.images->emplace_back(std::string("predicted_") + name, file);
  }
  if (fs::exists(fs::path(execute_folder) / "final_executed.npy")) {
    const Positionsd real = ReadPositions((fs::path(execute_folder) / "final_executed.npy").string());
    for (const auto& [name, view] : {std::pair{"front", View::kFront}, std::pair{"top", View::kTop}}) {
      const std::string file = std::string("executed_vs_target_") + name + ".png";
      WritePng((fs::path(folder) / file).string(), RenderOverlay(real, target, view, options));
      summary.images->emplace_back(std::string("executed_") + name, file);
    }
  }
  summary.provenance = CurrentProvenance(ThreadCount(), 0);
  return summary;
}

}  // namespace

namespace {

// What each image shows, as a sentence with its colours named (reports/render.h: the
// target in blue, a prediction in orange).
std::vector<std::pair<std::string, std::string>> Captions(const std::string& kind, const std::string& name,
                                                          const RenderSummary& summary) {
  std::vector<std::pair<std::string, std::string>> captions;
  if (kind == "evaluate") {
    const std::string frame = summary.frame ? std::to_string(*summary.frame) : "last";
    for (const char* view : {"front", "top"}) {
      captions.emplace_back(std::string("overlay_") + view,
                            name + ": frame " + frame + " (the last) of test trajectory 0, " + view +
                                " view; orange: the GNS rollout, blue: the MPM's sand.");
    }
    captions.emplace_back("side_by_side_front",
                          name + ": frame " + frame +
                              " of test trajectory 0, front view; left the GNS rollout, right the MPM (sand and cup).");
    captions.emplace_back("video", name + ": the GNS rollout of test trajectory 0, front view.");
  } else {
    for (const char* view : {"front", "top"}) {
      captions.emplace_back(std::string("predicted_") + view, name + ": final sand, " + view +
                                                                  " view; orange: as the planning dynamics predict it "
                                                                  "under the optimal trajectory, blue: the target.");
      captions.emplace_back(std::string("executed_") + view,
                            name + ": final sand, " + view +
                                " view; orange: the MPM executing the optimal trajectory, blue: the target.");
    }
  }
  return captions;
}

// A render job of `from`'s output drawn by `draw`, its label in the summary.
StageJob RenderJob(const std::string& kind, const StageJob& from, double seconds,
                   std::function<RenderSummary(const std::string&)> draw) {
  StageJob job;
  job.stage = Stage::kRender;
  job.hash =
      ContentHash({"render " + kind, from.hash, std::to_string(kStoreSchemaVersion), std::to_string(kRenderVersion)});
  job.label = (kind == "evaluate" ? "model " : "plan ") + from.label;
  job.estimate_seconds = seconds;
  const std::string label = job.label;
  const std::string name = from.label;
  job.run = [kind, name, label, draw](const std::string& folder) {
    RenderSummary summary = draw(folder);
    summary.subject = label;
    if (summary.header.ok()) summary.captions = Captions(kind, name, summary);
    return StageSummary(summary);
  };
  return job;
}

}  // namespace

std::vector<StageJob> RenderJobs(const std::vector<StageJob>& evaluate, const std::vector<StageJob>& execute,
                                 const StageJob& dataset, const Store& store) {
  std::vector<StageJob> jobs;
  const std::string dataset_folder = JobFolder(store, dataset);
  for (const StageJob& e : evaluate) {
    const std::string input = JobFolder(store, e);
    jobs.push_back(RenderJob(
        "evaluate", e, 3, [=](const std::string& folder) { return RenderEvaluation(input, dataset_folder, folder); }));
    jobs.back().inputs = {InputOf(e), InputOf(dataset)};
  }
  for (const StageJob& x : execute) {
    const std::string input = JobFolder(store, x);
    jobs.push_back(RenderJob("plan", x, 1, [=](const std::string& folder) { return RenderPlan(input, folder); }));
    jobs.back().inputs = {InputOf(x)};  // and the plan it executed: its target and predicted sand
    jobs.back().inputs.insert(jobs.back().inputs.end(), x.inputs.begin(), x.inputs.end());
  }
  return jobs;
}

}  // namespace grain
