#include "models/gns/checkpoint.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <set>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/fields.h"
#include "formats/safetensors.h"

namespace grain {
namespace {

// Version 2 carries a grain.digest (formats/safetensors.h), which reading requires; version 1
// (without) is still read.
constexpr const char* kFormat = "gns-checkpoint-2";
constexpr const char* kFormatWithoutDigest = "gns-checkpoint-1";

// Fields visitors to and from JSON (common/fields.h).
class JsonWriter {
 public:
  explicit JsonWriter(nlohmann::ordered_json* out) : out_(*out) {}
  template <class T>
  void Field(const char* key, const T& value, const char*, const Bounds& = Bounds::Any()) {
    if constexpr (std::is_enum_v<T>) {
      out_[key] = ToString(value);
    } else {
      out_[key] = value;
    }
  }
  template <class S>
  void Section(const char* key, const S& section, const char*) {
    nlohmann::ordered_json inner = nlohmann::ordered_json::object();
    JsonWriter writer(&inner);
    S::Fields(section, writer);
    out_[key] = inner;
  }

 private:
  nlohmann::ordered_json& out_;
};

// Strict: a key the visited fields do not name (a newer grain's option, a typo) is an error
// (Finish), not dropped without a word: the model read would not be the model written.
class JsonReader {
 public:
  JsonReader(const nlohmann::json& in, std::string where) : in_(in), where_(std::move(where)) {}
  template <class T>
  void Field(const char* key, T& value, const char*, const Bounds& = Bounds::Any()) {
    known_.insert(key);
    if (!in_.contains(key)) return;
    try {
      if constexpr (std::is_enum_v<T>) {
        if (!EnumFromString(in_.at(key).get<std::string>(), &value)) {
          throw UserError(where_ + ": key '" + key + "' is " + in_.at(key).dump() + "; valid: " + EnumChoices<T>());
        }
      } else {
        value = in_.at(key).get<T>();
      }
    } catch (const nlohmann::json::exception&) {
      throw UserError(where_ + ": key '" + key + "' has the wrong type: " + in_.at(key).dump());
    }
  }
  template <class S>
  void Section(const char* key, S& section, const char*) {
    known_.insert(key);
    if (!in_.contains(key)) return;
    JsonReader reader(in_.at(key), where_ + " " + key);
    S::Fields(section, reader);
    reader.Finish();
  }
  // Throws UserError naming the first key no field named.
  void Finish() const {
    if (!in_.is_object()) throw UserError(where_ + ": not a JSON object: " + in_.dump().substr(0, 60));
    for (const auto& [key, unused] : in_.items()) {
      if (known_.count(key) == 0) {
        std::string valid;
        for (const std::string& k : known_) valid += (valid.empty() ? "" : ", ") + k;
        throw UserError(where_ + ": unknown key '" + key +
                        "' (written by another version of grain? this one reads: " + valid + ")");
      }
    }
  }

 private:
  const nlohmann::json& in_;
  std::string where_;
  std::set<std::string> known_;
};

}  // namespace

NetworkShape ShapeOf(const ModelConfig& config) {
  FeatureSpec features;
  features.C = config.C;
  features.control_inputs = config.control_inputs;
  features.cup_distance = config.cup_features == CupFeatures::kDistance;
  features.rest_flag = config.rest_statistics;
  NetworkShape shape;
  shape.node_in = features.NodeWidth();
  shape.edge_in = FeatureSpec::kEdgeWidth;
  shape.latent = config.latent;
  shape.hidden = config.hidden;
  shape.hidden_layers = config.hidden_layers;
  shape.K = config.K;
  return shape;
}

namespace {

template <class Fn>
void ForEachMlp(NetworkParameters<float>& network, Fn&& fn) {
  fn("node_encoder", network.node_encoder);
  fn("edge_encoder", network.edge_encoder);
  for (size_t k = 0; k < network.edge_update.size(); ++k) {
    fn("processor." + std::to_string(k) + ".edge", network.edge_update[k]);
    fn("processor." + std::to_string(k) + ".node", network.node_update[k]);
  }
  fn("decoder", network.decoder);
}

nlohmann::ordered_json Vector3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Vector3d Vector3FromJson(const nlohmann::json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

template <class Matrix>
Tensor ToTensor(const Matrix& m, bool vector) {
  Tensor tensor;
  if (vector) {
    tensor.shape = {static_cast<long long>(m.size())};
  } else {
    tensor.shape = {static_cast<long long>(m.rows()), static_cast<long long>(m.cols())};
  }
  tensor.data.assign(m.data(), m.data() + m.size());
  return tensor;
}

template <class Matrix>
void FromTensor(const Checkpoint& checkpoint, const std::string& name, const std::string& path, Matrix* m) {
  const auto it = checkpoint.tensors.find(name);
  if (it == checkpoint.tensors.end()) throw UserError(path + ": the checkpoint has no tensor '" + name + "'");
  const Tensor& tensor = it->second;
  long long count = 1;
  for (long long d : tensor.shape) count *= d;
  if (count != static_cast<long long>(m->size()) || (m->cols() > 1 && tensor.shape.size() != 2) ||
      (m->cols() > 1 && (tensor.shape[0] != m->rows() || tensor.shape[1] != m->cols()))) {
    throw UserError(path + ": tensor '" + name + "' has " + std::to_string(count) + " values in shape [" +
                    (tensor.shape.empty() ? std::string() : std::to_string(tensor.shape[0])) +
                    (tensor.shape.size() > 1 ? ", " + std::to_string(tensor.shape[1]) : std::string()) +
                    "]; its model config wants [" + std::to_string(m->rows()) + ", " + std::to_string(m->cols()) + "]");
  }
  // A weight that is not finite makes every rollout diverge, far from the file that caused it.
  const auto bad = std::find_if(tensor.data.begin(), tensor.data.end(), [](float v) { return !std::isfinite(v); });
  if (bad != tensor.data.end()) {
    throw UserError(path + ": tensor '" + name + "' holds " + FormatNumber(*bad) + " at index " +
                    std::to_string(bad - tensor.data.begin()) + "; every value must be finite");
  }
  std::copy(tensor.data.begin(), tensor.data.end(), m->data());
}

}  // namespace

void AddNetworkTensors(const NetworkParameters<float>& network, const std::string& prefix, Checkpoint* out) {
  NetworkParameters<float> copy = network;
  ForEachMlp(copy, [&](const std::string& name, const MlpParameters<float>& mlp) {
    const std::string mlp_prefix = prefix + name;
    for (size_t l = 0; l < mlp.weight.size(); ++l) {
      out->tensors[mlp_prefix + ".linear" + std::to_string(l) + ".weight"] = ToTensor(mlp.weight[l], false);
      out->tensors[mlp_prefix + ".linear" + std::to_string(l) + ".bias"] = ToTensor(mlp.bias[l], true);
    }
    if (mlp.norm_scale.size() > 0) {
      out->tensors[mlp_prefix + ".norm.weight"] = ToTensor(mlp.norm_scale, true);
      out->tensors[mlp_prefix + ".norm.bias"] = ToTensor(mlp.norm_shift, true);
    }
  });
}

void ReadNetworkTensors(const Checkpoint& in, const std::string& prefix, const std::string& path,
                        NetworkParameters<float>* network) {
  ForEachMlp(*network, [&](const std::string& name, MlpParameters<float>& mlp) {
    const std::string mlp_prefix = prefix + name;
    for (size_t l = 0; l < mlp.weight.size(); ++l) {
      FromTensor(in, mlp_prefix + ".linear" + std::to_string(l) + ".weight", path, &mlp.weight[l]);
      FromTensor(in, mlp_prefix + ".linear" + std::to_string(l) + ".bias", path, &mlp.bias[l]);
    }
    if (mlp.norm_scale.size() > 0) {
      FromTensor(in, mlp_prefix + ".norm.weight", path, &mlp.norm_scale);
      FromTensor(in, mlp_prefix + ".norm.bias", path, &mlp.norm_shift);
    }
  });
}

void RequireOnlyTensors(const Checkpoint& in,
                        const std::vector<std::pair<std::string, const NetworkParameters<float>*>>& parts,
                        const std::string& path) {
  Checkpoint expected;
  for (const auto& [prefix, network] : parts) AddNetworkTensors(*network, prefix, &expected);
  for (const auto& [name, tensor] : in.tensors) {
    if (expected.tensors.count(name) == 0) {
      throw UserError(path + ": tensor '" + name + "' is not one of the model's (" +
                      std::to_string(expected.tensors.size()) +
                      " tensors, named as its config gives them): the file is of another model or damaged");
    }
  }
}

std::string ModelConfigJson(const ModelConfig& config) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  JsonWriter writer(&out);
  ModelConfig::Fields(config, writer);
  return out.dump();
}

ModelConfig ModelConfigFromJson(const std::string& json, const std::string& where) {
  nlohmann::json in;
  try {
    in = nlohmann::json::parse(json);
  } catch (const nlohmann::json::exception& e) {
    throw UserError(where + ": the model config is not JSON: " + e.what());
  }
  ModelConfig config;
  JsonReader reader(in, where + ": grain.model");
  ModelConfig::Fields(config, reader);
  reader.Finish();
  std::string why;
  if (!config.IsValid(&why)) throw UserError(where + ": model config: " + why);
  return config;
}

LearnedSimulator MakeLearnedSimulator(const ModelConfig& config, const DatasetMetadata& metadata, uint64_t seed,
                                      const CupConfig& cup) {
  LearnedSimulator model;
  model.features.C = config.C;
  model.features.control_inputs = config.control_inputs;
  model.features.cup_distance = config.cup_features == CupFeatures::kDistance;
  model.features.cup_range = config.cup_range;
  model.features.cup = cup;
  model.features.cup_frame = config.frame == Frame::kCup;
  model.features.rest_flag = config.rest_statistics;
  model.features.rest_speed = config.rest_speed;
  model.frame_seconds = metadata.dt;
  // The contact constraint is how a rollout is run, set by whoever rolls out (evaluation,
  // planning, grain rollout): training and its validation use the learned dynamics alone,
  // as the train job's hash leaves it out.
  model.features.radius = config.graph.radius;
  model.features.boundary_range = config.boundary_range;
  model.clamp_to_bounds = config.clamp_to_bounds;
  for (int d = 0; d < 3; ++d) {
    model.features.lower(d) = metadata.bounds[d][0];
    model.features.upper(d) = metadata.bounds[d][1];
  }
  // A component that never moves in the training data would divide by zero.
  const auto floor = [](const Eigen::Vector3d& s) { return s.cwiseMax(1e-12); };
  model.features.vel_mean = metadata.statistics.vel_mean;
  model.features.vel_std = floor(metadata.statistics.vel_std);
  model.acc_mean = metadata.statistics.acc_mean;
  model.acc_std = floor(metadata.statistics.acc_std);
  model.graph = config.graph;
  model.precision = UsablePrecision(config.precision);
  std::mt19937_64 generator(seed);
  model.network = MakeNetwork(ShapeOf(config), &generator);
  return model;
}

void SaveCheckpoint(const std::string& path, const LearnedSimulator& model, const ModelConfig& config,
                    const std::map<std::string, std::string>& extra_metadata) {
  Checkpoint checkpoint;
  AddNetworkTensors(model.network, "", &checkpoint);
  checkpoint.metadata = extra_metadata;
  checkpoint.metadata["grain.format"] = kFormat;
  checkpoint.metadata["grain.model"] = ModelConfigJson(config);
  const NetworkShape shape = ShapeOf(config);
  checkpoint.metadata["grain.network"] = nlohmann::ordered_json{
      {"node_in", shape.node_in},
      {"edge_in", shape.edge_in},
      {"latent", shape.latent},
      {"hidden", shape.hidden},
      {"hidden_layers", shape.hidden_layers},
      {"K", shape.K},
      {"out", shape.out}}.dump();
  nlohmann::ordered_json normalisation{
      {"lower", Vector3Json(model.features.lower)},       {"upper", Vector3Json(model.features.upper)},
      {"vel_mean", Vector3Json(model.features.vel_mean)}, {"vel_std", Vector3Json(model.features.vel_std)},
      {"acc_mean", Vector3Json(model.acc_mean)},          {"acc_std", Vector3Json(model.acc_std)}};
  if (config.rest_statistics) {
    normalisation["rest_acc_mean"] = Vector3Json(model.rest_acc_mean);
    normalisation["rest_acc_std"] = Vector3Json(model.rest_acc_std);
  }
  checkpoint.metadata["grain.normalisation"] = normalisation.dump();
  nlohmann::ordered_json cup = nlohmann::ordered_json::object();
  JsonWriter cup_writer(&cup);
  CupConfig::Fields(model.features.cup, cup_writer);
  checkpoint.metadata["grain.cup"] = cup.dump();
  WriteSafetensors(path, checkpoint);
}

namespace {

// The normalisation a rollout divides by and clamps to (grain.normalisation): finite, the
// stds above 0 and each bound below its upper one, or a model rolls out "ok" far off.
DatasetMetadata CheckpointNormalisation(const Checkpoint& checkpoint, const std::string& path) {
  DatasetMetadata metadata;
  try {
    const nlohmann::json norm = nlohmann::json::parse(checkpoint.metadata.at("grain.normalisation"));
    const Eigen::Vector3d lower = Vector3FromJson(norm.at("lower")), upper = Vector3FromJson(norm.at("upper"));
    for (int d = 0; d < 3; ++d) metadata.bounds[d] = {lower(d), upper(d)};
    metadata.statistics.vel_mean = Vector3FromJson(norm.at("vel_mean"));
    metadata.statistics.vel_std = Vector3FromJson(norm.at("vel_std"));
    metadata.statistics.acc_mean = Vector3FromJson(norm.at("acc_mean"));
    metadata.statistics.acc_std = Vector3FromJson(norm.at("acc_std"));
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.normalisation: " + e.what());
  }
  const auto refuse = [&path](const std::string& key, int d, double value, const char* valid) {
    throw UserError(path + ": grain.normalisation's " + key + "[" + std::to_string(d) + "] is " + FormatNumber(value) +
                    "; valid: " + valid);
  };
  const MotionStatistics& s = metadata.statistics;
  for (int d = 0; d < 3; ++d) {
    const auto& [lower, upper] = metadata.bounds[d];
    if (!std::isfinite(lower)) refuse("lower", d, lower, "a finite number");
    if (!std::isfinite(upper) || upper <= lower) refuse("upper", d, upper, "a finite number above lower");
    if (!std::isfinite(s.vel_mean(d))) refuse("vel_mean", d, s.vel_mean(d), "a finite number");
    if (!std::isfinite(s.acc_mean(d))) refuse("acc_mean", d, s.acc_mean(d), "a finite number");
    if (!std::isfinite(s.vel_std(d)) || s.vel_std(d) <= 0) refuse("vel_std", d, s.vel_std(d), "a finite number > 0");
    if (!std::isfinite(s.acc_std(d)) || s.acc_std(d) <= 0) refuse("acc_std", d, s.acc_std(d), "a finite number > 0");
  }
  return metadata;
}

// model.rest_statistics: the resting sand's acceleration statistics, which such a model's
// grain.normalisation must hold (finite, the std above 0) and any other must not.
void ReadRestNormalisation(const Checkpoint& checkpoint, const ModelConfig& config, const std::string& path,
                           LearnedSimulator* model) {
  nlohmann::json norm;
  try {
    norm = nlohmann::json::parse(checkpoint.metadata.at("grain.normalisation"));
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.normalisation: " + e.what());
  }
  const bool has = norm.contains("rest_acc_mean") || norm.contains("rest_acc_std");
  if (!config.rest_statistics) {
    if (has) {
      throw UserError(path + ": grain.normalisation has rest_acc_mean or rest_acc_std but grain.model's " +
                      "rest_statistics is false; valid: both with rest_statistics: true, neither without");
    }
    return;
  }
  if (!norm.contains("rest_acc_mean") || !norm.contains("rest_acc_std")) {
    throw UserError(path + ": grain.model has rest_statistics: true but grain.normalisation lacks " +
                    (norm.contains("rest_acc_mean") ? "rest_acc_std" : "rest_acc_mean"));
  }
  try {
    model->rest_acc_mean = Vector3FromJson(norm.at("rest_acc_mean"));
    model->rest_acc_std = Vector3FromJson(norm.at("rest_acc_std"));
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.normalisation: " + e.what());
  }
  for (int d = 0; d < 3; ++d) {
    if (!std::isfinite(model->rest_acc_mean(d)) || !std::isfinite(model->rest_acc_std(d)) ||
        model->rest_acc_std(d) <= 0) {
      throw UserError(path + ": grain.normalisation's rest_acc_mean[" + std::to_string(d) + "] " +
                      FormatNumber(model->rest_acc_mean(d)) + " or rest_acc_std[" + std::to_string(d) + "] " +
                      FormatNumber(model->rest_acc_std(d)) + "; valid: finite numbers, the std > 0");
    }
  }
}

CupConfig CheckpointCup(const Checkpoint& checkpoint, const std::string& path) {
  CupConfig cup;
  if (!checkpoint.metadata.count("grain.cup")) return cup;
  nlohmann::json in;
  try {
    in = nlohmann::json::parse(checkpoint.metadata.at("grain.cup"));
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.cup: " + e.what());
  }
  JsonReader reader(in, path + ": grain.cup");
  CupConfig::Fields(cup, reader);
  reader.Finish();
  std::string why;
  if (!cup.IsValid(&why)) throw UserError(path + ": grain.cup: " + why);
  return cup;
}

// grain.network, when present, is the shape the model config gives (the tensors are then
// checked against that shape one by one).
void RequireNetworkOfConfig(const Checkpoint& checkpoint, const ModelConfig& config, const std::string& path) {
  const auto text = checkpoint.metadata.find("grain.network");
  if (text == checkpoint.metadata.end()) return;
  nlohmann::json network;
  try {
    network = nlohmann::json::parse(text->second);
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": malformed grain.network: " + e.what());
  }
  const NetworkShape shape = ShapeOf(config);
  const std::pair<const char*, int> expected[] = {{"node_in", shape.node_in},
                                                  {"edge_in", shape.edge_in},
                                                  {"latent", shape.latent},
                                                  {"hidden", shape.hidden},
                                                  {"hidden_layers", shape.hidden_layers},
                                                  {"K", shape.K},
                                                  {"out", shape.out}};
  if (!network.is_object()) throw UserError(path + ": grain.network is not a JSON object");
  for (const auto& [key, value] : expected) {
    const auto stored = network.find(key);
    if (stored == network.end() || !stored->is_number_integer() || stored->get<long long>() != value) {
      throw UserError(path + ": grain.network's " + key + " is " +
                      (stored == network.end() ? std::string("absent") : stored->dump()) + " but grain.model gives " +
                      std::to_string(value) + "; the metadata contradicts itself");
    }
  }
}

}  // namespace

namespace {

// A file from before digests (gns-checkpoint-1) is read when named (the store holds none:
// its train jobs write version 2, and its manifests cover them) with the checks a file
// without a digest allows: the tensors its config names and no other, their shapes,
// finite values, the normalisation. A flipped bit that leaves a weight finite cannot be
// found in it, and grain says so once per file.
void NoteWithoutDigest(const std::string& path) {
  static std::mutex mutex;
  static std::set<std::string> noted;
  std::lock_guard<std::mutex> lock(mutex);
  if (!noted.insert(path).second) return;
  std::fprintf(stderr,
               "note: %s is a gns-checkpoint-1 file, from before digests: its tensors, shapes and values were checked, "
               "but damage that leaves them finite cannot be found (write it again with a current grain to add one)\n",
               path.c_str());
}

}  // namespace

LoadedCheckpoint LoadCheckpoint(const std::string& path) {
  const Checkpoint checkpoint = ReadSafetensors(path);
  const auto format = checkpoint.metadata.find("grain.format");
  if (format == checkpoint.metadata.end() || (format->second != kFormat && format->second != kFormatWithoutDigest)) {
    throw UserError(path + ": not a grain GNS checkpoint (its metadata has no grain.format \"" + kFormat + "\")");
  }
  if (format->second == kFormat && checkpoint.digest.empty()) {
    throw UserError(path + ": the file is damaged: a " + kFormat + " checkpoint without its grain.digest");
  }
  for (const char* key : {"grain.model", "grain.normalisation"}) {
    if (!checkpoint.metadata.count(key)) throw UserError(path + ": the checkpoint's metadata has no " + key);
  }
  LoadedCheckpoint loaded;
  loaded.metadata = checkpoint.metadata;
  loaded.config = ModelConfigFromJson(checkpoint.metadata.at("grain.model"), path);
  RequireNetworkOfConfig(checkpoint, loaded.config, path);
  loaded.model = MakeLearnedSimulator(loaded.config, CheckpointNormalisation(checkpoint, path), 0,
                                      CheckpointCup(checkpoint, path));
  ReadRestNormalisation(checkpoint, loaded.config, path, &loaded.model);
  ReadNetworkTensors(checkpoint, "", path, &loaded.model.network);
  RequireOnlyTensors(checkpoint, {{"", &loaded.model.network}}, path);
  if (format->second == kFormatWithoutDigest) NoteWithoutDigest(path);
  return loaded;
}

namespace {

// The first key (dotted) where `have` and `want` differ, with both values ("absent" where a
// side lacks it); "" when they are equal.
std::string FirstDifference(const nlohmann::json& have, const nlohmann::json& want, std::string* have_value,
                            std::string* want_value) {
  const nlohmann::json difference = nlohmann::json::diff(want, have);
  if (difference.empty()) return "";
  const std::string pointer = difference.front().at("path").get<std::string>();
  const nlohmann::json::json_pointer at(pointer);
  *have_value = have.contains(at) ? have.at(at).dump() : "absent";
  *want_value = want.contains(at) ? want.at(at).dump() : "absent";
  std::string key = pointer.substr(1);
  std::replace(key.begin(), key.end(), '/', '.');
  return key;
}

}  // namespace

void RequireSameCup(const LoadedCheckpoint& loaded, const CupConfig& scene, const std::string& path,
                    const std::string& scene_source) {
  if (loaded.metadata.count("grain.cup") == 0) return;  // from before grain.cup: nothing to hold it to
  nlohmann::ordered_json trained = nlohmann::ordered_json::object(), asked = nlohmann::ordered_json::object();
  JsonWriter trained_writer(&trained), asked_writer(&asked);
  CupConfig::Fields(loaded.model.features.cup, trained_writer);
  CupConfig::Fields(scene, asked_writer);
  std::string have, want;
  const std::string key =
      FirstDifference(nlohmann::json::parse(trained.dump()), nlohmann::json::parse(asked.dump()), &have, &want);
  if (key.empty()) return;
  throw UserError(path + ": the model was trained with another cup: scene.cup." + key + " is " + have +
                  " in the checkpoint but " + want + " in " + scene_source +
                  " (its cup features, contact and records would be of a cup it never saw)");
}

void RequireSameModel(const ModelConfig& checkpoint, const ModelConfig& wanted, const std::string& path) {
  // How the model is rolled out is not the model.
  ModelConfig trained = checkpoint, asked = wanted;
  trained.rollout_precision = asked.rollout_precision = RolloutPrecision::kModel;
  trained.cup_contact = asked.cup_contact = CupContact::kNone;
  std::string have, want;
  const std::string key = FirstDifference(nlohmann::json::parse(ModelConfigJson(trained)),
                                          nlohmann::json::parse(ModelConfigJson(asked)), &have, &want);
  if (key.empty()) return;
  throw UserError(path + ": the checkpoint is of another model config: model." + key + " is " + have +
                  " in the checkpoint but " + want + " in the config");
}

}  // namespace grain
