#include "models/gns/train_state.h"

#include <cstring>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/safetensors.h"
#include "models/gns/checkpoint.h"

namespace grain {
namespace {

// Version 2 carries a grain.digest (formats/safetensors.h), required on reading.
constexpr const char* kFormat = "gns-train-state-2";

uint64_t Bits(double value) {
  uint64_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  return bits;
}

double FromBits(const nlohmann::json& j) {
  const uint64_t bits = j.get<uint64_t>();
  double value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

nlohmann::json BitsArray(const std::vector<double>& values) {
  nlohmann::json out = nlohmann::json::array();
  for (double v : values) out.push_back(Bits(v));
  return out;
}

}  // namespace

void SaveTrainState(const std::string& path, const TrainState& state, const std::string& identity) {
  Checkpoint file;
  AddNetworkTensors(state.network, "network.", &file);
  AddNetworkTensors(state.adam_first, "adam_first.", &file);
  AddNetworkTensors(state.adam_second, "adam_second.", &file);
  if (state.best) AddNetworkTensors(*state.best, "best.", &file);
  if (state.average_sum) AddNetworkTensors(*state.average_sum, "average.", &file);
  const TrainResult& r = state.result;
  nlohmann::json validation = nlohmann::json::array();
  for (const ValidationRecord& v : r.validation) {
    validation.push_back(
        {v.epoch, Bits(v.one_step_loss), Bits(v.rollout_sinkhorn), Bits(v.rollout_mean_sinkhorn), Bits(v.rollout_mse)});
  }
  const nlohmann::json json = {{"step", state.step},
                               {"adam_steps", state.adam_steps},
                               {"generator", state.generator},
                               {"epoch_total", Bits(state.epoch_total)},
                               {"observed_total", Bits(state.observed_total)},
                               {"observed_steps", state.observed_steps},
                               {"best_score", Bits(state.best_score)},
                               {"has_best", state.best.has_value()},
                               {"has_average", state.average_sum.has_value()},
                               {"average_updates", state.average_updates},
                               {"status", ToString(r.status)},
                               {"reason", r.reason},
                               {"epoch_loss", BitsArray(r.epoch_loss)},
                               {"validation", validation},
                               {"steps", r.steps},
                               {"steps_per_epoch", r.steps_per_epoch},
                               {"kept_epoch", r.kept_epoch},
                               {"seconds", Bits(r.seconds)}};
  file.metadata["grain.format"] = kFormat;
  file.metadata["grain.identity"] = identity;
  file.metadata["grain.state"] = json.dump();
  WriteSafetensors(path, file);
}

TrainState LoadTrainState(const std::string& path, const NetworkParameters<float>& like, const std::string& identity) {
  const Checkpoint file = ReadSafetensors(path);
  const auto format = file.metadata.find("grain.format");
  if (format == file.metadata.end() || format->second != kFormat) {
    throw UserError(path + ": not a grain training state (its metadata has no grain.format \"" + kFormat + "\")");
  }
  if (file.digest.empty()) {
    throw UserError(path + ": the file is damaged: a " + kFormat + " training state without its grain.digest");
  }
  const auto id = file.metadata.find("grain.identity");
  if (id == file.metadata.end() || id->second != identity) {
    throw UserError(path +
                    ": a training state of another job (another model, training config, dataset, thread count or "
                    "build of grain); resume it with those it was trained with");
  }
  const auto text = file.metadata.find("grain.state");
  if (text == file.metadata.end()) throw UserError(path + ": the training state's metadata has no grain.state");
  TrainState state;
  try {
    const nlohmann::json json = nlohmann::json::parse(text->second);
    // Every key read, and no other: a key this grain does not know is a state it cannot
    // resume faithfully.
    static const std::set<std::string> keys = {
        "step",       "adam_steps", "generator",   "epoch_total",     "observed_total", "observed_steps",
        "best_score", "has_best",   "has_average", "average_updates", "status",         "reason",
        "epoch_loss", "validation", "steps",       "steps_per_epoch", "kept_epoch",     "seconds"};
    if (!json.is_object()) throw UserError(path + ": grain.state is not a JSON object");
    for (const auto& [key, unused] : json.items()) {
      if (keys.count(key) == 0) throw UserError(path + ": grain.state has an unknown key '" + key + "'");
    }
    state.step = json.at("step").get<int>();
    state.adam_steps = json.at("adam_steps").get<long long>();
    state.generator = json.at("generator").get<std::string>();
    state.epoch_total = FromBits(json.at("epoch_total"));
    state.observed_total = FromBits(json.at("observed_total"));
    state.observed_steps = json.at("observed_steps").get<int>();
    state.best_score = FromBits(json.at("best_score"));
    state.average_updates = json.at("average_updates").get<long long>();
    TrainResult& r = state.result;
    if (const std::string status = json.at("status").get<std::string>(); !EnumFromString(status, &r.status)) {
      throw UserError(path + ": grain.state's status is " + status + "; valid: " + EnumChoices<JobStatus>());
    }
    r.reason = json.at("reason").get<std::string>();
    for (const nlohmann::json& v : json.at("epoch_loss")) r.epoch_loss.push_back(FromBits(v));
    for (const nlohmann::json& v : json.at("validation")) {
      r.validation.push_back(
          {v.at(0).get<int>(), FromBits(v.at(1)), FromBits(v.at(2)), FromBits(v.at(3)), FromBits(v.at(4))});
    }
    r.steps = json.at("steps").get<int>();
    r.steps_per_epoch = json.at("steps_per_epoch").get<int>();
    r.kept_epoch = json.at("kept_epoch").get<int>();
    r.seconds = FromBits(json.at("seconds"));
    state.network = like;
    state.adam_first = like;
    state.adam_second = like;
    ReadNetworkTensors(file, "network.", path, &state.network);
    ReadNetworkTensors(file, "adam_first.", path, &state.adam_first);
    ReadNetworkTensors(file, "adam_second.", path, &state.adam_second);
    if (json.at("has_best").get<bool>()) {
      state.best = like;
      ReadNetworkTensors(file, "best.", path, &*state.best);
    }
    if (json.at("has_average").get<bool>()) {
      state.average_sum = like;
      ReadNetworkTensors(file, "average.", path, &*state.average_sum);
    }
    std::vector<std::pair<std::string, const NetworkParameters<float>*>> parts = {
        {"network.", &state.network}, {"adam_first.", &state.adam_first}, {"adam_second.", &state.adam_second}};
    if (state.best) parts.emplace_back("best.", &*state.best);
    if (state.average_sum) parts.emplace_back("average.", &*state.average_sum);
    RequireOnlyTensors(file, parts, path);
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.state: " + e.what());
  }
  if (state.step < 0 || state.observed_steps < 0 || state.adam_steps < 0) {
    throw UserError(path + ": grain.state has a negative step count");
  }

  return state;
}

}  // namespace grain
