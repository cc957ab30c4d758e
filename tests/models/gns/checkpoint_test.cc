#include "models/gns/checkpoint.h"

#include <filesystem>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace grain
