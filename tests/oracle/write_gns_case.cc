// Writes one GNS case for tests/oracle/gns_torch_oracle.py: a checkpoint of a randomly
// initialised (then perturbed) network, a radius graph over a random cloud with its
// features, grain's predicted accelerations, and grain's gradient of the masked L1 loss
// against a random target, itself written as a checkpoint with the same tensor names.
//   write_gns_case DIR
#include <cstdio>
#include <random>
#include <string>

#include "formats/npy.h"
#include "models/gns/checkpoint.h"
#include "models/gns/optimizer.h"

namespace grain {
namespace {

void WriteRows(const std::string& path, const MatrixRows<double>& m) {
  WriteNpy(path, m.data(), {static_cast<size_t>(m.rows()), static_cast<size_t>(m.cols())});
}

int Run(const std::string& dir) {
  std::mt19937_64 generator(11);
  ModelConfig config;
  config.K = 4;
  config.C = 5;
  config.latent = 64;
  config.hidden = 64;
  config.graph.radius = 0.1;
  DatasetMetadata metadata;
  metadata.bounds = {{{0, 1}, {0, 1}, {0, 1}}};
  metadata.statistics.vel_std = metadata.statistics.acc_std = Eigen::Vector3d::Ones();
  LearnedSimulator model = MakeLearnedSimulator(config, metadata, 3);
  // LayerNorm parameters away from (1, 0), so that the oracle checks they are used.
  std::normal_distribution<float> normal;
  auto perturb = [&](MlpParameters<float>& mlp) {
    for (int i = 0; i < mlp.norm_scale.size(); ++i) mlp.norm_scale(i) += 0.2f * normal(generator);
    for (int i = 0; i < mlp.norm_shift.size(); ++i) mlp.norm_shift(i) += 0.2f * normal(generator);
  };
  perturb(model.network.node_encoder);
  perturb(model.network.edge_encoder);
  for (auto& m : model.network.edge_update) perturb(m);
  for (auto& m : model.network.node_update) perturb(m);
  SaveCheckpoint(dir + "/model.safetensors", model, config);

  const int n = 400;
  Positionsf positions(n, 3);
  std::uniform_real_distribution<float> unit(0.0f, 0.5f);
  for (int i = 0; i < positions.size(); ++i) positions.data()[i] = unit(generator);
  const Graph graph = BuildRadiusGraph(positions, model.graph);
  MatrixRows<float> nodes(n, model.features.NodeWidth()), edges(static_cast<Eigen::Index>(graph.edges()), 4);
  for (int i = 0; i < nodes.size(); ++i) nodes.data()[i] = normal(generator);
  for (int i = 0; i < edges.size(); ++i) edges.data()[i] = normal(generator);
  MatrixRows<float> target(n, 3);
  for (int i = 0; i < target.size(); ++i) target.data()[i] = normal(generator);
  std::vector<char> mask(n);
  for (int i = 0; i < n; ++i) mask[i] = i % 3 != 0;  // two thirds "sand"

  NetworkTape<float> tape;
  const MatrixRows<float> prediction = NetworkForward(model.network, graph, nodes, edges, &tape);
  MatrixRows<float> d_prediction;
  const float loss = L1Loss(prediction, target, mask, &d_prediction);
  NetworkParameters<float> grad = model.network.ZerosLike();
  NetworkBackward(model.network, graph, tape, d_prediction, &grad);
  LearnedSimulator gradient_model = model;
  gradient_model.network = grad;
  SaveCheckpoint(dir + "/gradient.safetensors", gradient_model, config, {{"loss", std::to_string(loss)}});

  // The same in bf16 products (bf16.h), for the oracle's torch.autocast(bfloat16) check.
  if (bf16::Available()) {
    const NetworkPack pack = PackNetwork(model.network, true);
    NetworkTape<float> tape16;
    const MatrixRows<float> prediction16 = NetworkForward(model.network, graph, nodes, edges, &tape16, &pack);
    MatrixRows<float> d16;
    const float loss16 = L1Loss(prediction16, target, mask, &d16);
    NetworkParameters<float> grad16 = model.network.ZerosLike();
    NetworkBackward(model.network, graph, tape16, d16, &grad16, &pack);
    LearnedSimulator gradient16 = model;
    gradient16.network = grad16;
    SaveCheckpoint(dir + "/gradient_bf16.safetensors", gradient16, config, {{"loss", std::to_string(loss16)}});
    WriteRows(dir + "/prediction_bf16.npy", prediction16.cast<double>());
  } else if (bf16::CpuHasBf16Units()) {
    std::fprintf(stderr, "this CPU has AVX512-BF16 but no bf16 kernel is usable: %s\n", bf16::Unavailable().c_str());
    return 1;
  } else {
    std::printf("no bf16 case: %s\n", bf16::Unavailable().c_str());
  }
  WriteRows(dir + "/nodes.npy", nodes.cast<double>());
  WriteRows(dir + "/edges.npy", edges.cast<double>());
  MatrixRows<double> index(static_cast<Eigen::Index>(graph.edges()), 2), mask_rows(n, 1);
  for (size_t e = 0; e < graph.edges(); ++e) index(e, 0) = graph.senders[e], index(e, 1) = graph.receivers[e];
  for (int i = 0; i < n; ++i) mask_rows(i, 0) = mask[i];
  WriteRows(dir + "/senders_receivers.npy", index);
  WriteRows(dir + "/mask.npy", mask_rows);
  WriteRows(dir + "/target.npy", target.cast<double>());
  WriteRows(dir + "/prediction.npy", prediction.cast<double>());
  std::printf("%d nodes, %zu edges, loss %.6g\n", n, graph.edges(), loss);
  return 0;
}

}  // namespace
}  // namespace grain

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: write_gns_case DIR\n");
    return 2;
  }
  return grain::Run(argv[1]);
}
