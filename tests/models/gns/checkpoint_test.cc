#include "models/gns/checkpoint.h"

#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/safetensors.h"
#include "tests/test_util.h"

namespace grain {
namespace {

class CheckpointTest : public testing::TempDirTest {};

DatasetMetadata Metadata() {
  DatasetMetadata metadata;
  metadata.bounds = {{{0, 0.3}, {0, 0.4}, {0, 0.25}}};
  metadata.statistics.vel_mean = {1e-5, -2e-5, 3e-4};
  metadata.statistics.vel_std = {1e-3, 2e-3, 3e-3};
  metadata.statistics.acc_mean = {0, 1e-6, -9.8e-4};
  metadata.statistics.acc_std = {1e-4, 2e-4, 3e-4};
  return metadata;
}

template <class T>
bool BitwiseEqual(const T& a, const T& b) {
  // memcmp of a null pointer is undefined even for 0 bytes (an empty bias has no data).
  return a.size() == b.size() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(a.data()[0]) * a.size()) == 0);
}

TEST_F(CheckpointTest, RoundTripIsBitwiseForEveryParameterAndTheNormalisation) {
  ModelConfig config;
  config.K = 3, config.C = 2, config.latent = 16, config.hidden = 8, config.control_inputs = false;
  config.graph.max_neighbours = 7;
  const LearnedSimulator model = MakeLearnedSimulator(config, Metadata(), 9);
  const std::string path = Path("model.safetensors");
  SaveCheckpoint(path, model, config, {{"note", "x"}});
  const LoadedCheckpoint loaded = LoadCheckpoint(path);
  EXPECT_EQ(ModelConfigJson(loaded.config), ModelConfigJson(config));
  EXPECT_EQ(loaded.metadata.at("note"), "x");
  const auto same_mlp = [](const MlpParameters<float>& a, const MlpParameters<float>& b) {
    bool same = a.weight.size() == b.weight.size() && BitwiseEqual(a.norm_scale, b.norm_scale) &&
                BitwiseEqual(a.norm_shift, b.norm_shift);
    for (size_t l = 0; same && l < a.weight.size(); ++l) {
      same = BitwiseEqual(a.weight[l], b.weight[l]) && BitwiseEqual(a.bias[l], b.bias[l]);
    }
    return same;
  };
  EXPECT_TRUE(same_mlp(loaded.model.network.node_encoder, model.network.node_encoder));
  EXPECT_TRUE(same_mlp(loaded.model.network.edge_encoder, model.network.edge_encoder));
  EXPECT_TRUE(same_mlp(loaded.model.network.decoder, model.network.decoder));
  ASSERT_EQ(loaded.model.network.edge_update.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(same_mlp(loaded.model.network.edge_update[k], model.network.edge_update[k])) << k;
    EXPECT_TRUE(same_mlp(loaded.model.network.node_update[k], model.network.node_update[k])) << k;
  }
  EXPECT_TRUE(BitwiseEqual(loaded.model.features.vel_std, model.features.vel_std));
  EXPECT_TRUE(BitwiseEqual(loaded.model.features.upper, model.features.upper));
  EXPECT_TRUE(BitwiseEqual(loaded.model.acc_mean, model.acc_mean));
  EXPECT_EQ(loaded.model.features.NodeWidth(), 3 * 2 + 7);
  EXPECT_EQ(loaded.model.graph.max_neighbours, 7);
}

TEST_F(CheckpointTest, ACheckpointOfAnotherConfigIsRejectedNamingTheKey) {
  ModelConfig config;
  config.K = 2, config.latent = 8, config.hidden = 8;
  ModelConfig other = config;
  other.K = 4;
  try {
    RequireSameModel(config, other, "m.safetensors");
    FAIL() << "accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("model.K is 2 in the checkpoint but 4"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(RequireSameModel(config, config, "m.safetensors"));
}

TEST_F(CheckpointTest, ASafetensorsFileThatIsNotAGnsCheckpointIsRejected) {
  Checkpoint plain;
  plain.tensors["w"] = Tensor{{2}, {1.0f, 2.0f}};
  WriteSafetensors(Path("plain.safetensors"), plain);
  EXPECT_THROW(LoadCheckpoint(Path("plain.safetensors")), UserError);
  // A tensor of the wrong shape.
  ModelConfig config;
  config.K = 1, config.latent = 4, config.hidden = 4;
  SaveCheckpoint(Path("m.safetensors"), MakeLearnedSimulator(config, Metadata(), 1), config);
  Checkpoint raw = ReadSafetensors(Path("m.safetensors"));
  raw.tensors["decoder.linear0.weight"].shape = {2, 8};
  WriteSafetensors(Path("m.safetensors"), raw);
  try {
    LoadCheckpoint(Path("m.safetensors"));
    FAIL() << "accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("decoder.linear0.weight"), std::string::npos) << e.what();
  }
}

ModelConfig TinyConfig() {
  ModelConfig config;
  config.K = 1, config.C = 2, config.latent = 4, config.hidden = 4;
  return config;
}

// One bit flipped in any byte of a checkpoint (its digest, formats/safetensors.h) is refused
// naming the file: none rolls out as a model that is not the one trained.
TEST_F(CheckpointTest, ACheckpointWithOneBitFlippedAnywhereIsRefusedNamingIt) {
  const ModelConfig config = TinyConfig();
  SaveCheckpoint(Path("m.safetensors"), MakeLearnedSimulator(config, Metadata(), 3), config, {{"grain.note", "x"}});
  const std::vector<std::string> accepted =
      testing::AcceptedBitFlips(Path("m.safetensors"), [](const std::string& p) { LoadCheckpoint(p); });
  EXPECT_TRUE(accepted.empty()) << accepted.size() << " accepted, first: " << accepted.front();
}

// Normalisation and shape metadata that a rollout would divide by or clamp to, written with
// a valid digest (as a tool would): each refused naming the key.
TEST_F(CheckpointTest, ANormalisationThatCannotBeAModelsOrMetadataContradictingItselfIsRefusedNamingTheKey) {
  const ModelConfig config = TinyConfig();
  SaveCheckpoint(Path("m.safetensors"), MakeLearnedSimulator(config, Metadata(), 3), config);
  const Checkpoint good = ReadSafetensors(Path("m.safetensors"));
  const auto with = [&](const std::string& key, const std::string& from, const std::string& to) {
    Checkpoint bad = good;
    std::string& text = bad.metadata.at(key);
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    return bad;
  };
  const nlohmann::json norm = nlohmann::json::parse(good.metadata.at("grain.normalisation"));
  const std::string vel_std = norm.at("vel_std").dump(), upper = norm.at("upper").dump();
  const std::vector<std::pair<Checkpoint, std::string>> cases = {
      {with("grain.normalisation", vel_std, "[0.0,0.002,0.003]"), "vel_std[0] is 0"},
      {with("grain.normalisation", vel_std, "[0.001,-0.002,0.003]"), "vel_std[1] is -0.002"},
      {with("grain.normalisation", norm.at("acc_std").dump(), "[0.001,0.002,0.0]"), "acc_std[2] is 0"},
      {with("grain.normalisation", upper, "[0.0,0.4,0.25]"), "upper[0] is 0"},
      {with("grain.network", "\"K\":1", "\"K\":3"), "grain.network's K is 3"},
  };
  testing::ExpectEachRefusedNamingIt(cases, Path("bad"), WriteSafetensors, LoadCheckpoint);
}

// Issue 37: a reader takes all of a file or refuses it. Written with a valid digest (as a
// newer grain or another tool would): an unknown grain.model or grain.cup key, a tensor the
// config does not name, a weight that is not finite; and a header naming a tensor twice
// (JSON keeps the last). Each refused naming the file and what is wrong.
TEST_F(CheckpointTest, AReaderRefusesWhatItDoesNotKnowAnExtraOrDuplicateTensorAndANonFiniteWeight) {
  const ModelConfig config = TinyConfig();
  SaveCheckpoint(Path("m.safetensors"), MakeLearnedSimulator(config, Metadata(), 3), config);
  const Checkpoint good = ReadSafetensors(Path("m.safetensors"));
  std::vector<std::pair<Checkpoint, std::string>> cases = {
      {testing::WithMetadataKey(good, "grain.model", "attention_heads", 4),
       "grain.model: unknown key 'attention_heads'"},
      {testing::WithMetadataKey(good, "grain.cup", "handle", true), "grain.cup: unknown key 'handle'"},
  };
  {
    Checkpoint bad = good;
    bad.tensors["decoder.linear9.weight"] = bad.tensors.begin()->second;
    cases.emplace_back(bad, "tensor 'decoder.linear9.weight' is not one of the model's");
  }
  {
    Checkpoint bad = good;
    bad.tensors.at("decoder.linear0.bias").data[1] = std::numeric_limits<float>::quiet_NaN();
    cases.emplace_back(bad, "tensor 'decoder.linear0.bias' holds nan at index 1");
  }
  {
    Checkpoint bad = good;
    bad.tensors.at("node_encoder.linear0.weight").data[0] = std::numeric_limits<float>::infinity();
    cases.emplace_back(bad, "tensor 'node_encoder.linear0.weight' holds inf at index 0");
  }
  testing::ExpectEachRefusedNamingIt(cases, Path("bad"), WriteSafetensors, LoadCheckpoint);
  // A tensor named twice in the header: the file as a tool would write it by hand.
  std::string bytes = testing::ReadText(Path("m.safetensors"));
  uint64_t length = 0;
  for (int i = 0; i < 8; ++i) length |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[i])) << (8 * i);
  std::string header = bytes.substr(8, length);
  const size_t entry = header.find("\"decoder.linear0.bias\"");
  ASSERT_NE(entry, std::string::npos);
  const size_t end = header.find('}', entry);
  header.insert(1, header.substr(entry, end + 1 - entry) + ",");
  header.append((8 - header.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  std::ofstream(Path("twice.safetensors"), std::ios::binary | std::ios::trunc)
      << out << header << bytes.substr(8 + length);
  try {
    ReadSafetensors(Path("twice.safetensors"));
    ADD_FAILURE() << "accepted a tensor named twice";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("names 'decoder.linear0.bias' twice"), std::string::npos) << e.what();
  }
}

// A checkpoint of the format before digests (gns-checkpoint-1) still loads; one of the
// current format whose digest is gone is damaged.
TEST_F(CheckpointTest, ACheckpointFromBeforeDigestsLoadsAndACurrentOneWithoutItsDigestIsRefused) {
  const ModelConfig config = TinyConfig();
  SaveCheckpoint(Path("m.safetensors"), MakeLearnedSimulator(config, Metadata(), 3), config);
  Checkpoint old = ReadSafetensors(Path("m.safetensors"));
  old.metadata["grain.format"] = "gns-checkpoint-1";
  WriteSafetensors(Path("old.safetensors"), old);
  // Without the digest WriteSafetensors adds: rewrite the header by hand.
  std::string bytes = testing::ReadText(Path("old.safetensors"));
  uint64_t length = 0;
  for (int i = 0; i < 8; ++i) length |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[i])) << (8 * i);
  nlohmann::ordered_json header = nlohmann::ordered_json::parse(bytes.substr(8, length));
  header["__metadata__"].erase("grain.digest");
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((text.size() >> (8 * i)) & 0xff);
  const std::string data = bytes.substr(8 + length);
  std::ofstream(Path("old.safetensors"), std::ios::binary | std::ios::trunc) << out << text << data;
  EXPECT_EQ(ReadSafetensors(Path("old.safetensors")).digest, "");
  EXPECT_NO_THROW(LoadCheckpoint(Path("old.safetensors")));
  header["__metadata__"]["grain.format"] = "gns-checkpoint-2";
  text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((text.size() >> (8 * i)) & 0xff);
  std::ofstream(Path("stripped.safetensors"), std::ios::binary | std::ios::trunc) << out << text << data;
  try {
    LoadCheckpoint(Path("stripped.safetensors"));
    FAIL() << "accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("without its grain.digest"), std::string::npos) << e.what();
  }
}

TEST_F(CheckpointTest, RestStatisticsRoundTripAndACheckpointMissingOrContradictingThemIsRefused) {
  ModelConfig config;
  config.K = 2, config.C = 2, config.latent = 8, config.hidden = 8;
  config.rest_statistics = true;
  config.rest_speed = 2e-4;
  LearnedSimulator model = MakeLearnedSimulator(config, Metadata(), 3);
  EXPECT_EQ(model.features.NodeWidth(), 3 * 2 + 7 + 3 + 1);
  EXPECT_EQ(model.network.node_encoder.weight[0].cols(), model.features.NodeWidth());
  model.rest_acc_mean = Eigen::Vector3d(1e-7, -2e-7, 3e-7);
  model.rest_acc_std = Eigen::Vector3d(4e-6, 5e-6, 6e-6);
  const std::string path = Path("rest.safetensors");
  SaveCheckpoint(path, model, config);
  const LoadedCheckpoint loaded = LoadCheckpoint(path);
  EXPECT_TRUE(BitwiseEqual(loaded.model.rest_acc_mean, model.rest_acc_mean));
  EXPECT_TRUE(BitwiseEqual(loaded.model.rest_acc_std, model.rest_acc_std));
  EXPECT_TRUE(loaded.model.features.rest_flag);
  EXPECT_EQ(loaded.model.features.rest_speed, 2e-4);
  // Rewritten with a valid digest (as a tool would): the normalisation's rest std removed,
  // or rest statistics added to a model without rest_statistics.
  const auto rewritten = [&](const std::string& from, const std::string& name, const auto& edit) {
    Checkpoint checkpoint = ReadSafetensors(from);
    edit(&checkpoint);
    const std::string out = Path(name);
    WriteSafetensors(out, checkpoint);
    return out;
  };
  const std::string without = rewritten(path, "without.safetensors", [](Checkpoint* c) {
    nlohmann::json norm = nlohmann::json::parse(c->metadata.at("grain.normalisation"));
    norm.erase("rest_acc_std");
    c->metadata["grain.normalisation"] = norm.dump();
  });
  const auto expect_refused = [](const std::string& file, const std::string& naming) {
    try {
      LoadCheckpoint(file);
      ADD_FAILURE() << file << " loaded; expected an error naming " << naming;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(naming), std::string::npos) << e.what();
    }
  };
  expect_refused(without, "lacks rest_acc_std");
  ModelConfig plain_config = config;
  plain_config.rest_statistics = false;
  SaveCheckpoint(Path("plain.safetensors"), MakeLearnedSimulator(plain_config, Metadata(), 3), plain_config);
  const std::string contradicting =
      rewritten(Path("plain.safetensors"), "contradicting.safetensors", [](Checkpoint* c) {
        nlohmann::json norm = nlohmann::json::parse(c->metadata.at("grain.normalisation"));
        norm["rest_acc_mean"] = {0.0, 0.0, 0.0};
        norm["rest_acc_std"] = {1.0, 1.0, 1.0};
        c->metadata["grain.normalisation"] = norm.dump();
      });
  expect_refused(contradicting, "rest_statistics");
}

}  // namespace
}  // namespace grain
