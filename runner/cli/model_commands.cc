#include "runner/cli/model_commands.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "models/gns/checkpoint.h"
#include "models/gns/rollout.h"
#include "models/gns/train_state.h"
#include "runner/cli/commands.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/model_stages.h"
#include "runner/pipeline/study_file.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

// The model point of a request: --study with --point, or --config (and --set).
SweepPoint RequestedPoint(const ModelCommandRequest& request, bool required) {
  if (!request.point.empty() && !request.config.empty()) {
    throw UserError("--point " + request.point + " and --config " + request.config +
                    ": give one model, a study's sweep point (--study with --point) or a config of its own (--config)");
  }
  if (!request.point.empty()) {
    if (request.study.empty()) throw UserError("--point " + request.point + " needs --study, the study it is from");
    if (!request.sets.empty()) {
      throw UserError(
          "--set changes --config; a sweep point is as its study defines it (give the changed model as "
          "--config, or change the study)");
    }
    const StudyFile file = LoadStudy(request.study, {});
    std::string names;
    for (const SweepPoint& point : file.sweep.points) {
      if (point.name == request.point) return point;
      names += (names.empty() ? "" : ", ") + point.name;
    }
    throw UserError(request.study + ": the sweep has no point '" + request.point + "'; its points: " + names);
  }
  if (request.config.empty() && required) {
    throw UserError("give the model with --config FILE (model: and train: sections) or --study FILE --point NAME");
  }
  SweepPoint point;
  point.name = request.config.empty() ? "" : fs::path(request.config).stem().string();
  point.config = LoadConfig<ModelPoint>(request.config, request.sets);
  return point;
}

CupConfig RequestedCup(const ModelCommandRequest& request) {
  return request.study.empty() ? CupConfig{} : LoadStudy(request.study, {}).study.scene.cup;
}

void WriteSummary(const std::string& folder, const std::string& text) {
  WriteFileAtomically((fs::path(folder) / "summary.json").string(), text + "\n");
}

// --out must be new (or an empty folder), so that no earlier result is overwritten.
void RequireNewOut(const ModelCommandRequest& request, bool folder) {
  if (request.out.empty()) throw UserError("--out is required");
  std::error_code error;
  if (!fs::exists(request.out, error)) return;
  if (folder && fs::is_directory(request.out, error) && fs::is_empty(request.out, error)) return;
  throw UserError("--out " + request.out + ": already exists; give a new " + (folder ? "folder" : "file") +
                  " (grain does not overwrite earlier results)");
}

LoadedCheckpoint CheckedCheckpoint(const ModelCommandRequest& request) {
  RequireReadableFile(request.checkpoint, "a GNS checkpoint");
  LoadedCheckpoint loaded = LoadCheckpoint(request.checkpoint);
  if (!request.config.empty() || !request.point.empty()) {
    RequireSameModel(loaded.config, RequestedPoint(request, false).config.model, request.checkpoint);
  }
  return loaded;
}

// The rollouts' precision: the given config's or point's model.rollout_precision (the
// checkpoint's own precision without one).
RolloutPrecision RequestedRolloutPrecision(const ModelCommandRequest& request) {
  if (request.config.empty() && request.point.empty()) return RolloutPrecision::kModel;
  return RequestedPoint(request, false).config.model.rollout_precision;
}

// The rollouts' contact constraint: the given config's or point's model.cup_contact (none
// without one).
CupContact RequestedCupContact(const ModelCommandRequest& request) {
  if (request.config.empty() && request.point.empty()) return CupContact::kNone;
  return RequestedPoint(request, false).config.model.cup_contact;
}

}  // namespace

// A killed `grain train --out OUT` leaves its half-written folder OUT.tmp.<pid> with the
// state it saved; once a run resumed from it has written OUT, that folder is spent.
void RemoveKilledAttempt(const std::string& out, const std::string& state) {
  const fs::path target = fs::path(out).lexically_normal();
  const std::string stem = (target.has_filename() ? target : target.parent_path()).string() + ".tmp.";
  for (fs::path folder = fs::path(state).lexically_normal().parent_path(); folder.has_filename();
       folder = folder.parent_path()) {
    const std::string name = folder.string();
    if (name.rfind(stem, 0) == 0 && name.size() > stem.size() &&
        name.find_first_not_of("0123456789", stem.size()) == std::string::npos) {
      std::error_code error;
      fs::remove_all(folder, error);
      return;
    }
  }
}

int RunTrainCommand(const ModelCommandRequest& request) {
  RequireNewOut(request, true);
  const SweepPoint point = RequestedPoint(request, true);
  if (point.config.model.cup_features != CupFeatures::kNone && request.study.empty()) {
    throw UserError("model.cup_features " + ToString(point.config.model.cup_features) +
                    ": give --study (the cup's shape the features read is the study's scene.cup)");
  }
  if (point.config.train.cup_weight != 1 && request.study.empty()) {
    throw UserError("train.cup_weight: give --study (the cup whose nearby sand it weighs is the study's scene.cup)");
  }
  TrainSummary summary;
  std::string state;
  if (!request.resume.empty()) {
    for (const fs::path& candidate : {fs::path(request.resume) / "resume" / "state.safetensors",
                                      fs::path(request.resume) / "state.safetensors", fs::path(request.resume)}) {
      if (fs::is_regular_file(candidate)) {
        state = candidate.string();
        break;
      }
    }
    if (state.empty()) {
      throw UserError("--resume " + request.resume +
                      ": holds no training state (resume/state.safetensors, which a train with "
                      "train.checkpoint_every > 0 writes into its folder)");
    }
  }
  WriteFolderAtomically(request.out, [&](const std::string& folder) {
    if (!state.empty()) {
      // TrainModel takes up the state it finds in its folder. Asked for by name, one that
      // cannot be resumed is an error (the folder is then removed), not a fresh start.
      fs::create_directories(fs::path(folder) / "resume");
      fs::copy_file(state, fs::path(folder) / "resume" / "state.safetensors");
    }
    try {
      summary = TrainModel(
          request.dataset, point, folder, RequestedCup(request),
          [](const std::string& line) { std::fprintf(stderr, "train: %s\n", line.c_str()); }, request.log_every,
          state.empty() ? BadTrainState::kStartOver : BadTrainState::kRefuse);
    } catch (const UserError& e) {
      // A refused state is named as the user gave it, not as its copy in the folder.
      std::string message = e.what();
      const std::string copy = (fs::path(folder) / "resume" / "state.safetensors").string();
      for (size_t at; !state.empty() && (at = message.find(copy)) != std::string::npos;) {
        message.replace(at, copy.size(), state);
      }
      throw UserError(message);
    }
    WriteSummary(folder, SummaryJson(summary));
  });
  if (!state.empty()) RemoveKilledAttempt(request.out, state);
  std::printf("%s: %s, %d steps in %.1f s%s\n", (fs::path(request.out) / "model.safetensors").string().c_str(),
              ToString(summary.header.status).c_str(), summary.steps, summary.seconds,
              summary.header.ok() ? "" : (", " + summary.header.reason).c_str());
  return summary.header.ok() ? 0 : 1;
}

int RunRolloutCommand(const ModelCommandRequest& request) {
  RequireNewOut(request, false);
  LoadedCheckpoint loaded = CheckedCheckpoint(request);
  loaded.model.precision = RolloutPrecisionFor(loaded.config, RequestedRolloutPrecision(request));
  loaded.model.cup_contact = RequestedCupContact(request);
  const fs::path path = fs::path(request.dataset) / (request.split + ".h5");
  ReadDatasetMetadata(request.dataset);
  if (!fs::is_regular_file(path))
    throw UserError(request.dataset + ": the dataset has no split '" + request.split + "'");
  const std::vector<Trajectory> split = ReadDatasetSplit(request.dataset, request.split);
  if (split.empty()) throw UserError(path.string() + ": the " + request.split + " split has no trajectories");
  if (request.index < 0 || request.index >= static_cast<int>(split.size())) {
    throw UserError("--index " + std::to_string(request.index) + ": the " + request.split + " split has " +
                    std::to_string(split.size()) + " trajectories (valid: 0.." + std::to_string(split.size() - 1) +
                    ")");
  }
  Trajectory rollout = split[request.index];
  if (static_cast<int>(rollout.position.size()) <= loaded.config.C + 1) {
    throw UserError(path.string() + ": the trajectory is too short for C = " + std::to_string(loaded.config.C));
  }
  const size_t frames = rollout.position.size();
  rollout.position = Rollout(loaded.model, rollout.position, rollout.particle_type, CupPosesOf(rollout));
  const bool whole = rollout.position.size() == frames;
  rollout.cup_pose.resize(std::min(rollout.cup_pose.size(), rollout.position.size()));
  WriteSplit(request.out, {rollout});
  std::printf("%s: %zu frames%s\n", request.out.c_str(), rollout.position.size(),
              whole ? "" : " (the rollout diverged; it stops at the first frame that left the scene)");
  return whole ? 0 : 1;
}

int RunEvaluateCommand(const ModelCommandRequest& request) {
  RequireNewOut(request, true);
  const LoadedCheckpoint loaded = CheckedCheckpoint(request);
  // The scene's cup: --study's (which must be the checkpoint's), else the one it was trained with.
  const CupConfig cup = request.study.empty() ? loaded.model.features.cup : RequestedCup(request);
  EvaluateSummary summary;
  WriteFolderAtomically(request.out, [&](const std::string& folder) {
    summary = EvaluateModel(request.checkpoint, request.dataset, cup, {}, EvaluationOptions{}, folder,
                            RequestedRolloutPrecision(request), RequestedCupContact(request));
    WriteSummary(folder, SummaryJson(summary));
  });
  for (const auto& [split, values] : summary.splits) {
    if (!values.mean_sinkhorn) {
      std::printf("%s: %d trajectories, none rolled out without diverging\n", split.c_str(), values.trajectories);
      continue;
    }
    std::printf("%s: %d of %d trajectories rolled out, mean rollout S_eps %.4g, final S_eps %.4g, final W2 %.4g m\n",
                split.c_str(), values.ok, values.trajectories, *values.mean_sinkhorn, values.final_sinkhorn.value_or(0),
                values.final_w2.value_or(0));
  }
  return summary.header.ok() ? 0 : 1;
}

Command AddTrainCommand(CLI::App* app) {
  auto request = std::make_shared<ModelCommandRequest>();
  CLI::App* train = app->add_subcommand("train", "train one GNS on a dataset folder (outside the store)");
  train->add_option("dataset", request->dataset, "dataset folder (train.h5, valid.h5, metadata.json)")->required();
  train->add_option("--config", request->config, "model point YAML with model: and train: sections");
  train->add_option("--set", request->sets, "override a key of --config: --set model.K=4")
      ->type_name("KEY=VALUE")
      ->take_all();
  train->add_option("--study", request->study, "take the model from this study's sweep (with --point)");
  train->add_option("--point", request->point, "the sweep point's name, e.g. base or K=4");
  train->add_option("--out", request->out, "folder for model.safetensors and summary.json")->required();
  train->add_option("--log-every", request->log_every, "a progress line on stderr every N steps (default 100)")
      ->check(CLI::Range(1, 1 << 30));
  train->add_option("--resume", request->resume,
                    "go on from the training state a killed train left: its folder (e.g. OUT.tmp.<pid>, with "
                    "resume/state.safetensors) or the state file");
  return {train, [request] { return RunTrainCommand(*request); }};
}

Command AddRolloutCommand(CLI::App* app) {
  auto request = std::make_shared<ModelCommandRequest>();
  CLI::App* rollout = app->add_subcommand("rollout", "roll a checkpoint out along one dataset trajectory");
  rollout->add_option("checkpoint", request->checkpoint, "model.safetensors")->required();
  rollout->add_option("dataset", request->dataset, "dataset folder")->required();
  rollout->add_option("--split", request->split, "train, valid, test or targets (default test)");
  rollout->add_option("--index", request->index, "trajectory of the split (default 0)");
  rollout->add_option("--config", request->config, "check the checkpoint is this model point");
  rollout->add_option("--out", request->out, "the rollout as a one-trajectory .h5 split")->required();
  return {rollout, [request] { return RunRolloutCommand(*request); }};
}

Command AddEvaluateCommand(CLI::App* app) {
  auto request = std::make_shared<ModelCommandRequest>();
  CLI::App* evaluate = app->add_subcommand("evaluate", "evaluate a checkpoint on a dataset's valid and test splits");
  evaluate->add_option("checkpoint", request->checkpoint, "model.safetensors")->required();
  evaluate->add_option("dataset", request->dataset, "dataset folder")->required();
  evaluate->add_option("--config", request->config, "check the checkpoint is this model point");
  evaluate->add_option("--study", request->study, "the study whose cup counts leakage (default: the paper's)");
  evaluate->add_option("--out", request->out, "folder for summary.json and the rollouts")->required();
  return {evaluate, [request] { return RunEvaluateCommand(*request); }};
}

}  // namespace grain
