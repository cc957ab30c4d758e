#include "models/gns/trainer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/safetensors.h"
#include "models/gns/checkpoint.h"
#include "models/gns/train_state.h"
#include "models/gns/unroll.h"
#include "tests/test_util.h"

namespace grain {
namespace {

// Sand falling at a constant acceleration past a still row of cup particles.
std::vector<Trajectory> FallingSand() {
  std::vector<Trajectory> trajectories;
  for (int k = 0; k < 2; ++k) {
    Trajectory trajectory;
    const int sand = 20, cup = 5;
    trajectory.particle_type.assign(sand, 0);
    trajectory.particle_type.resize(sand + cup, 1);
    for (int t = 0; t < 20; ++t) {
      Positionsf p(sand + cup, 3);
      for (int i = 0; i < sand; ++i) {
        p.row(i) =
            Eigen::RowVector3f(0.03f + 0.005f * (i % 4) + 0.01f * k, 0.1f + 0.005f * (i / 4), 0.15f - 0.5e-4f * t * t);
      }
      for (int i = 0; i < cup; ++i) p.row(sand + i) = Eigen::RowVector3f(0.05f, 0.08f, 0.1f + 0.005f * i);
      trajectory.position.push_back(p);
      trajectory.cup_pose.push_back({0, 0});
    }
    trajectories.push_back(trajectory);
  }
  return trajectories;
}

std::vector<int> FramesOf(const std::vector<Trajectory>& trajectories) {
  std::vector<int> frames;
  for (const Trajectory& t : trajectories) frames.push_back(static_cast<int>(t.position.size()));
  return frames;
}

LearnedSimulator TinyModel() {
  LearnedSimulator model;
  model.features.C = 2;
  model.features.upper = Eigen::Vector3d(0.1, 0.2, 0.2);
  model.features.vel_std = Eigen::Vector3d::Constant(1e-3);
  model.acc_std = Eigen::Vector3d::Constant(1e-4);
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 16, shape.hidden = 16, shape.K = 1;
  std::mt19937_64 generator(3);
  model.network = MakeNetwork(shape, &generator);
  return model;
}

TEST(TrainerTest, TheSquaredErrorWithWeightAveragingLowersItsOneStepLossTenfoldAndKeepsTheAverage) {
  const std::vector<Trajectory> data = FallingSand();
  LearnedSimulator model = TinyModel();
  const double before = OneStepLoss(model, data, 20, false, true, 9);
  TrainConfig options;
  options.steps = 400;
  options.steps_per_epoch = 50;
  options.learning_rate = 3e-3;
  options.noise_std = 0;
  options.loss_norm = LossNorm::kL2;
  options.weight_average = 0.9;
  const TrainResult result = Train(&model, data, {}, options);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  const double after = OneStepLoss(model, data, 20, false, true, 9);
  EXPECT_LT(after, before / 10) << "before " << before << " after " << after;
  // The kept weights are the average, not the last step's: the same run without it differs.
  LearnedSimulator raw = TinyModel();
  options.weight_average = 0;
  ASSERT_EQ(Train(&raw, data, {}, options).status, JobStatus::kOk);
  EXPECT_NE(raw.network.decoder.weight.back(), model.network.decoder.weight.back());
}

TEST(TrainerTest, TrainingOnATinyDatasetLowersTheOneStepLossTenfold) {
  const std::vector<Trajectory> data = FallingSand();
  LearnedSimulator model = TinyModel();
  const double before = OneStepLoss(model, data, 20, false, false, 9);
  TrainConfig options;
  options.steps = 400;
  options.steps_per_epoch = 50;
  options.learning_rate = 3e-3;
  options.noise_std = 0;
  const TrainResult result = Train(&model, data, {}, options);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  const double after = OneStepLoss(model, data, 20, false, false, 9);
  EXPECT_LT(after, before / 10) << "before " << before << " after " << after;
  EXPECT_EQ(result.epoch_loss.size(), 8u);
  EXPECT_LT(result.epoch_loss.back(), result.epoch_loss.front());
}

// The mean unrolled loss (unroll.h) of `k` steps from every fourth frame of the data, true frames.
double MeanUnrolledLoss(const LearnedSimulator& model, const std::vector<Trajectory>& data, int k) {
  double total = 0;
  int count = 0;
  for (const Trajectory& trajectory : data) {
    for (int t = model.features.C; t + k < static_cast<int>(trajectory.position.size()); t += 4) {
      const std::vector<Positionsf> history(trajectory.position.begin() + t - model.features.C,
                                            trajectory.position.begin() + t + 1);
      const Positionsf offset = Positionsf::Zero(trajectory.position[t].rows(), 3);
      total += UnrolledLoss<float>(model, model.network, trajectory, t, history, k, offset, {}, nullptr);
      ++count;
    }
  }
  return total / count;
}

TEST(TrainerTest, UnrolledTrainingLowersTheFiveStepUnrolledLossTenfold) {
  const std::vector<Trajectory> data = FallingSand();
  LearnedSimulator model = TinyModel();
  const double before = MeanUnrolledLoss(model, data, 5);
  TrainConfig options;
  options.steps = 300;
  options.steps_per_epoch = 50;
  options.learning_rate = 3e-3;
  options.noise_std = 0;
  options.loss_norm = LossNorm::kL2;
  options.unroll = 5;
  std::string why;
  ASSERT_TRUE(options.IsValid(&why)) << why;
  const TrainResult result = Train(&model, data, {}, options);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  const double after = MeanUnrolledLoss(model, data, 5);
  EXPECT_LT(after, before / 10) << "before " << before << " after " << after;
}

TEST(TrainerTest, AnUnrollIsRefusedWithTheOptionsItCannotScoreNamingThem) {
  TrainConfig options;
  options.unroll = 4;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));  // l1, the default
  EXPECT_NE(why.find("loss_norm: l2"), std::string::npos) << why;
  options.loss_norm = LossNorm::kL2;
  EXPECT_TRUE(options.IsValid(&why)) << why;
  options.pushforward = 2;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("pushforward: 0"), std::string::npos) << why;
  // A bounded target has nothing to score without an unroll.
  TrainConfig one_step;
  one_step.unroll_target = UnrollTarget::kBounded;
  EXPECT_FALSE(one_step.IsValid(&why));
  EXPECT_NE(why.find("unroll_target: bounded"), std::string::npos) << why;
}

TEST(TrainerTest, TheSameSeedAndThreadCountTrainTheSameWeights) {
  const std::vector<Trajectory> data = FallingSand();
  TrainConfig options;
  options.steps = 20;
  options.noise_std = 3e-4;
  for (int threads : {1, 2}) {
    SetThreadCount(threads);
    LearnedSimulator a = TinyModel(), b = TinyModel();
    Train(&a, data, {}, options);
    Train(&b, data, {}, options);
    EXPECT_EQ(a.network.decoder.weight.back(), b.network.decoder.weight.back()) << threads;
    EXPECT_EQ(a.network.edge_update[0].weight[0], b.network.edge_update[0].weight[0]) << threads;
    EXPECT_NE(a.network.decoder.weight.back(), TinyModel().network.decoder.weight.back());  // it trained
  }
  SetThreadCount(1);
}

TEST(TrainerTest, ValidationIsRecordedEveryMEpochsAndAtTheEnd) {
  const std::vector<Trajectory> data = FallingSand();
  LearnedSimulator model = TinyModel();
  TrainConfig options;
  options.steps = 70;
  options.steps_per_epoch = 10;  // 7 epochs
  options.validate_every = 3;
  options.validation_samples = 4;
  const TrainResult result = Train(&model, data, data, options);
  ASSERT_EQ(result.validation.size(), 3u);  // epochs 3, 6 and the last, 7
  EXPECT_EQ(result.validation[0].epoch, 3);
  EXPECT_EQ(result.validation[2].epoch, 7);
  for (const ValidationRecord& r : result.validation) {
    EXPECT_GT(r.one_step_loss, 0);
    EXPECT_GT(r.rollout_mse, 0);
  }
}

// The validation rollouts' mean per-frame S_eps of `model`, computed here as the evaluate
// stage does.
double ValidationScore(const LearnedSimulator& model, const std::vector<Trajectory>& valid, int rollouts) {
  EvaluationOptions options;
  options.exact_w2 = false;
  double total = 0;
  for (int k = 0; k < rollouts; ++k) total += EvaluateRollout(model, valid[k], options, nullptr).mean_sinkhorn;
  return total / rollouts;
}

TEST(TrainerTest, KeepingTheBestValidationReturnsTheWeightsOfItsLowestRecord) {
  const std::vector<Trajectory> data = FallingSand();
  TrainConfig options;
  options.steps = 120;
  options.steps_per_epoch = 10;  // 12 epochs, a record every 2
  options.learning_rate = 3e-3;
  options.validate_every = 2;
  options.validation_samples = 2;
  options.validation_rollouts = 2;
  options.keep = KeepWeights::kBestValidation;
  LearnedSimulator model = TinyModel();
  const TrainResult result = Train(&model, data, data, options);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  ASSERT_EQ(result.validation.size(), 6u);
  const auto best =
      std::min_element(result.validation.begin(), result.validation.end(),
                       [](const auto& a, const auto& b) { return a.rollout_mean_sinkhorn < b.rollout_mean_sinkhorn; });
  EXPECT_EQ(result.kept_epoch, best->epoch);
  // The returned model scores what its record says, recomputed from scratch.
  EXPECT_NEAR(ValidationScore(model, data, 2), best->rollout_mean_sinkhorn, 1e-12 + 1e-9 * best->rollout_mean_sinkhorn);
  // The same training keeping the last weights ends elsewhere unless the best was last.
  options.keep = KeepWeights::kLast;
  LearnedSimulator last = TinyModel();
  const TrainResult last_result = Train(&last, data, data, options);
  EXPECT_EQ(last_result.kept_epoch, 12);
  if (best->epoch != 12) {
    EXPECT_NE(last.network.decoder.weight.back(), model.network.decoder.weight.back());
  }
  EXPECT_LE(ValidationScore(model, data, 2), ValidationScore(last, data, 2) + 1e-15);
}

// Every parameter of a network, by name, as stored.
std::map<std::string, Tensor> Parameters(const NetworkParameters<float>& network) {
  Checkpoint checkpoint;
  AddNetworkTensors(network, "", &checkpoint);
  return checkpoint.tensors;
}

bool BitIdentical(const NetworkParameters<float>& a, const NetworkParameters<float>& b) {
  const auto pa = Parameters(a), pb = Parameters(b);
  if (pa.size() != pb.size()) return false;
  for (const auto& [name, tensor] : pa) {
    const std::vector<float>& other = pb.at(name).data;
    if (tensor.data.size() != other.size() ||
        std::memcmp(tensor.data.data(), other.data(), other.size() * sizeof(float)) != 0) {
      return false;
    }
  }
  return true;
}

class TrainResumeTest : public testing::TempDirTest {};

// The property the executor's resumption rests on: a run killed after any saved state and
// resumed from that state's file ends with the uninterrupted run's weights, curves and
// records, bit for bit. Saved every 7 steps (not an epoch's 10), with the moving average,
// validation records and best-validation weights all part of the state.
TEST_F(TrainResumeTest, ARunResumedFromAnySavedStateEndsBitIdenticalToTheUninterruptedRun) {
  const std::vector<Trajectory> data = FallingSand();
  TrainConfig options;
  options.steps = 60;
  options.steps_per_epoch = 10;
  options.learning_rate = 3e-3;
  options.validate_every = 2;
  options.validation_samples = 2;
  options.validation_rollouts = 1;
  options.weight_average = 0.9;
  options.keep = KeepWeights::kBestValidation;
  for (int threads : {1, 2}) {
    SetThreadCount(threads);
    std::vector<int> saved_at;
    TrainCheckpointing checkpointing;
    checkpointing.every = 7;
    checkpointing.save = [&](const TrainState& state) {
      saved_at.push_back(state.step);
      SaveTrainState(Path("state-" + std::to_string(state.step)), state, "job");
    };
    LearnedSimulator whole = TinyModel();
    const TrainResult uninterrupted = Train(&whole, data, data, options, {}, 100, checkpointing);
    ASSERT_EQ(uninterrupted.status, JobStatus::kOk) << uninterrupted.reason;
    ASSERT_EQ(saved_at, (std::vector<int>{7, 14, 21, 28, 35, 42, 49, 56}));  // never after the last step
    for (int step : saved_at) {
      const TrainState state = LoadTrainState(Path("state-" + std::to_string(step)), TinyModel().network, "job");
      EXPECT_EQ(state.step, step);
      // Every state a run saved passes the field checks a resumed run makes.
      EXPECT_NO_THROW(RequireResumable(state, ResolvedSchedule(options, 2, FramesOf(data)), "state"));
      TrainCheckpointing resuming;
      resuming.resume = &state;
      LearnedSimulator resumed = TinyModel();
      const TrainResult result = Train(&resumed, data, data, options, {}, 100, resuming);
      ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
      EXPECT_TRUE(BitIdentical(resumed.network, whole.network)) << "resumed at step " << step << ", " << threads;
      EXPECT_EQ(result.steps, uninterrupted.steps);
      EXPECT_EQ(result.kept_epoch, uninterrupted.kept_epoch);
      EXPECT_EQ(result.epoch_loss, uninterrupted.epoch_loss) << step;
      ASSERT_EQ(result.validation.size(), uninterrupted.validation.size());
      for (size_t v = 0; v < result.validation.size(); ++v) {
        EXPECT_EQ(result.validation[v].one_step_loss, uninterrupted.validation[v].one_step_loss);
        EXPECT_EQ(result.validation[v].rollout_mean_sinkhorn, uninterrupted.validation[v].rollout_mean_sinkhorn);
      }
    }
    // A state resumed by another job is refused, naming its file.
    try {
      LoadTrainState(Path("state-7"), TinyModel().network, "another job");
      ADD_FAILURE() << "a state of another job was taken";
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(Path("state-7")), std::string::npos) << e.what();
    }
  }
  SetThreadCount(1);
}

// An unrolled run (one-step samples, then 3-step unrolls from step 20) resumed from a state
// saved before and one after the switch ends as the uninterrupted run, bit for bit.
TEST_F(TrainResumeTest, AnUnrolledRunResumedFromASavedStateEndsBitIdenticalToTheUninterruptedRun) {
  const std::vector<Trajectory> data = FallingSand();
  TrainConfig options;
  options.steps = 40;
  options.steps_per_epoch = 10;
  options.learning_rate = 3e-3;
  options.loss_norm = LossNorm::kL2;
  options.unroll = 3;
  options.unroll_from = 20;
  options.unroll_target = UnrollTarget::kBounded;
  options.max_grad_norm = 0.5;  // the cap keeps nothing between steps
  std::map<int, TrainState> states;
  TrainCheckpointing checkpointing;
  checkpointing.every = 15;
  checkpointing.save = [&](const TrainState& state) {
    SaveTrainState(Path("unrolled-" + std::to_string(state.step)), state, "job");
    states[state.step] = LoadTrainState(Path("unrolled-" + std::to_string(state.step)), TinyModel().network, "job");
  };
  LearnedSimulator whole = TinyModel();
  ASSERT_EQ(Train(&whole, data, {}, options, {}, 100, checkpointing).status, JobStatus::kOk);
  ASSERT_EQ(states.size(), 2u);  // steps 15 and 30
  for (const auto& [step, state] : states) {
    TrainCheckpointing resuming;
    resuming.resume = &state;
    LearnedSimulator resumed = TinyModel();
    ASSERT_EQ(Train(&resumed, data, {}, options, {}, 100, resuming).status, JobStatus::kOk);
    EXPECT_TRUE(BitIdentical(resumed.network, whole.network)) << "resumed at step " << step;
  }
}

// A short run that saves its state at step 6 of 12, with the moving average in it.
TrainConfig SavedStateRun() {
  TrainConfig options;
  options.steps = 12;
  options.steps_per_epoch = 5;
  options.validate_every = 1;
  options.validation_samples = 1;
  options.validation_rollouts = 0;
  options.weight_average = 0.9;
  return options;
}

// The last state a short run saved (every 6 steps), at `path`.
void SaveAState(const std::string& path) {
  const std::vector<Trajectory> data = FallingSand();
  TrainCheckpointing checkpointing;
  checkpointing.every = 6;
  checkpointing.save = [&path](const TrainState& state) { SaveTrainState(path, state, "job"); };
  LearnedSimulator model = TinyModel();
  ASSERT_EQ(Train(&model, data, data, SavedStateRun(), {}, 100, checkpointing).status, JobStatus::kOk);
}

// A saved state's digest: one bit flipped anywhere in the file is refused naming it (a
// resumed run is never silently another run).
TEST_F(TrainResumeTest, AStateWithOneBitFlippedAnywhereIsRefusedNamingIt) {
  ASSERT_NO_FATAL_FAILURE(SaveAState(Path("state")));
  const NetworkParameters<float> like = TinyModel().network;
  const std::vector<std::string> accepted =
      testing::AcceptedBitFlips(Path("state"), [&like](const std::string& p) { LoadTrainState(p, like, "job"); });
  EXPECT_TRUE(accepted.empty()) << accepted.size() << " accepted, first: " << accepted.front();
}

// Issue 37: a state file written with a valid digest but holding what this grain does not
// write (a key of grain.state it does not know, a tensor of no part of the state) or what no
// saved run holds (a NaN Adam moment) is refused naming the file and the key or tensor,
// before training could end epochs later in "loss became nan".
TEST_F(TrainResumeTest, AStateWithAnUnknownKeyAnExtraTensorOrANanMomentIsRefusedNamingIt) {
  ASSERT_NO_FATAL_FAILURE(SaveAState(Path("state")));
  const NetworkParameters<float> like = TinyModel().network;
  const Checkpoint good = ReadSafetensors(Path("state"));
  std::vector<std::pair<Checkpoint, std::string>> cases = {
      {testing::WithMetadataKey(good, "grain.state", "momentum", 0.9), "grain.state has an unknown key 'momentum'"}};
  {
    Checkpoint bad = good;
    bad.tensors["ema.decoder.linear0.bias"] = bad.tensors.at("network.decoder.linear0.bias");
    cases.emplace_back(bad, "tensor 'ema.decoder.linear0.bias' is not one of the model's");
  }
  {
    Checkpoint bad = good;
    bad.tensors.at("adam_second.decoder.linear0.bias").data[0] = std::nanf("");
    cases.emplace_back(bad, "tensor 'adam_second.decoder.linear0.bias' holds nan");
  }
  testing::ExpectEachRefusedNamingIt(cases, Path("bad"), WriteSafetensors,
                                     [&like](const std::string& path) { LoadTrainState(path, like, "job"); });
}

// States whose fields cannot be a saved run's (a tool or a bug wrote them, with a valid
// digest): each refused naming the field, before Train's own invariants could abort.
TEST_F(TrainResumeTest, AStateWhoseFieldsCannotBeThisRunsIsRefusedNamingTheField) {
  const std::vector<Trajectory> data = FallingSand();
  const TrainConfig options = SavedStateRun();
  std::optional<TrainState> saved;
  TrainCheckpointing checkpointing;
  checkpointing.every = 6;
  checkpointing.save = [&](const TrainState& state) { saved = state; };
  LearnedSimulator model = TinyModel();
  ASSERT_EQ(Train(&model, data, data, options, {}, 100, checkpointing).status, JobStatus::kOk);
  ASSERT_TRUE(saved.has_value());
  const TrainConfig resolved = ResolvedSchedule(options, 2, FramesOf(data));
  EXPECT_NO_THROW(RequireResumable(*saved, resolved, "s"));
  const std::vector<std::pair<std::function<void(TrainState*)>, std::string>> faults = {
      {[](TrainState* s) { s->step = 1000000000; }, "step is 1000000000"},
      {[](TrainState* s) { s->step = -1; }, "step is -1"},
      {[](TrainState* s) { s->adam_steps = 5; }, "adam_steps is 5"},
      {[](TrainState* s) { s->average_sum.reset(); }, "average is absent"},
      {[](TrainState* s) { s->average_updates = 2; }, "average_updates is 2"},
      {[](TrainState* s) { s->observed_steps = 7; }, "observed_steps is 7"},
      {[](TrainState* s) { s->epoch_total = std::nan(""); }, "epoch_total is nan"},
      {[](TrainState* s) { s->generator = "not a generator"; }, "generator is not"},
      {[](TrainState* s) { s->result.epoch_loss.push_back(1); }, "epoch_loss is 2 epochs"},
      {[](TrainState* s) { s->result.steps_per_epoch = 4; }, "steps_per_epoch is 4"},
      {[](TrainState* s) { s->result.status = JobStatus::kFailed; }, "status is failed"},
      {[](TrainState* s) { s->best = s->network; }, "best is present"},
      {[](TrainState* s) { s->result.epoch_loss[0] = std::nan(""); }, "epoch_loss[0] is nan"},
  };
  for (const auto& [fault, expected] : faults) {
    TrainState bad = *saved;
    fault(&bad);
    try {
      RequireResumable(bad, resolved, "state.safetensors");
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("state.safetensors"), std::string::npos) << e.what();
    }
  }
}

TEST(TrainerTest, AGradientCapAboveEveryStepsNormTrainsTheSameWeightsAndOneBelowThemOthers) {
  const std::vector<Trajectory> data = FallingSand();
  TrainConfig options;
  options.steps = 20;
  options.noise_std = 3e-4;
  LearnedSimulator none = TinyModel(), above = TinyModel(), below = TinyModel();
  ASSERT_EQ(Train(&none, data, {}, options).status, JobStatus::kOk);
  options.max_grad_norm = 1e30;
  ASSERT_EQ(Train(&above, data, {}, options).status, JobStatus::kOk);
  EXPECT_TRUE(BitIdentical(none.network, above.network));
  options.max_grad_norm = 1e-3;
  ASSERT_EQ(Train(&below, data, {}, options).status, JobStatus::kOk);
  EXPECT_FALSE(BitIdentical(none.network, below.network));
}

}  // namespace
}  // namespace grain
