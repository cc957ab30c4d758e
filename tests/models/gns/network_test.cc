#include "models/gns/network.h"

#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "common/parallel.h"
#include "models/gns/optimizer.h"
#include "tests/test_util.h"

namespace grain {
namespace {

using MatrixD = MatrixRows<double>;

MatrixD Random(int rows, int cols, std::mt19937_64* generator) {
  return testing::RandomNormal<MatrixD>(rows, cols, generator);
}

struct Problem {
  Graph graph;
  MatrixD nodes, edges, weights;  // loss = sum(out .* weights)
};

double Loss(const NetworkParameters<double>& network, const Problem& problem) {
  NetworkTape<double> tape;
  return (NetworkForward(network, problem.graph, problem.nodes, problem.edges, &tape).array() * problem.weights.array())
      .sum();
}

// Largest relative difference between central differences and `analytic` over every
// entry of one parameter block.
template <class Block>
double WorstError(NetworkParameters<double>* network, Block* block, const Block& analytic, const Problem& problem) {
  const double h = 1e-6;
  double worst = 0;
  for (int i = 0; i < block->size(); ++i) {
    const double saved = block->data()[i];
    block->data()[i] = saved + h;
    const double plus = Loss(*network, problem);
    block->data()[i] = saved - h;
    const double minus = Loss(*network, problem);
    block->data()[i] = saved;
    const double numeric = (plus - minus) / (2 * h);
    worst = std::max(worst, std::abs(numeric - analytic.data()[i]) / std::max(1.0, std::abs(numeric)));
  }
  return worst;
}

double WorstErrorOfMlp(NetworkParameters<double>* network, MlpParameters<double>* mlp,
                       const MlpParameters<double>& grad, const Problem& problem) {
  double worst = 0;
  for (size_t layer = 0; layer < mlp->weight.size(); ++layer) {
    worst = std::max(worst, WorstError(network, &mlp->weight[layer], grad.weight[layer], problem));
    worst = std::max(worst, WorstError(network, &mlp->bias[layer], grad.bias[layer], problem));
  }
  if (mlp->norm_scale.size() > 0) {
    worst = std::max(worst, WorstError(network, &mlp->norm_scale, grad.norm_scale, problem));
    worst = std::max(worst, WorstError(network, &mlp->norm_shift, grad.norm_shift, problem));
  }
  return worst;
}

TEST(NetworkTest, EveryBlockOfTheFullNetworkMatchesFiniteDifferences) {
  std::mt19937_64 generator(5);
  NetworkShape shape;
  shape.node_in = 6, shape.edge_in = 4, shape.latent = 5, shape.hidden = 6, shape.K = 2;
  NetworkParameters<double> network = MakeNetwork(shape, &generator).Cast<double>();
  Problem problem;
  // A small graph with self edges and a hub, so that gathers and scatters repeat indices.
  problem.graph.nodes = 5;
  problem.graph.senders = {0, 1, 2, 3, 4, 1, 2, 3, 4, 0, 0};
  problem.graph.receivers = {0, 1, 2, 3, 4, 0, 0, 0, 0, 1, 2};
  problem.nodes = Random(5, shape.node_in, &generator);
  problem.edges = Random(11, shape.edge_in, &generator);
  problem.weights = Random(5, 3, &generator);
  NetworkTape<double> tape;
  NetworkForward(network, problem.graph, problem.nodes, problem.edges, &tape);
  NetworkParameters<double> grad = network.ZerosLike();
  NetworkBackward(network, problem.graph, tape, problem.weights, &grad);
  // Stated tolerance: 1e-6 relative, double evaluation of the float-initialised weights.
  EXPECT_LT(WorstErrorOfMlp(&network, &network.node_encoder, grad.node_encoder, problem), 1e-6) << "node encoder";
  EXPECT_LT(WorstErrorOfMlp(&network, &network.edge_encoder, grad.edge_encoder, problem), 1e-6) << "edge encoder";
  for (int k = 0; k < shape.K; ++k) {
    EXPECT_LT(WorstErrorOfMlp(&network, &network.edge_update[k], grad.edge_update[k], problem), 1e-6)
        << "edge block " << k;
    EXPECT_LT(WorstErrorOfMlp(&network, &network.node_update[k], grad.node_update[k], problem), 1e-6)
        << "node block " << k;
  }
  EXPECT_LT(WorstErrorOfMlp(&network, &network.decoder, grad.decoder, problem), 1e-6) << "decoder";
}

TEST(NetworkTest, TheFullMaskedL1LossMatchesFiniteDifferencesForEveryBlock) {
  std::mt19937_64 generator(12);
  NetworkShape shape;
  shape.node_in = 7, shape.latent = 6, shape.hidden = 5, shape.K = 2;
  NetworkParameters<double> network = MakeNetwork(shape, &generator).Cast<double>();
  Graph graph;
  graph.nodes = 6;
  for (int r = 0; r < 6; ++r) {
    for (int s = 0; s < 6; ++s) {
      if ((r + 2 * s) % 3 == 0) graph.senders.push_back(s), graph.receivers.push_back(r);
    }
  }
  const MatrixD nodes = Random(6, shape.node_in, &generator);
  const MatrixD edges = Random(static_cast<int>(graph.edges()), shape.edge_in, &generator);
  const MatrixD target = Random(6, 3, &generator);
  const std::vector<char> mask = {1, 1, 0, 1, 0, 1};  // L_g: rows 2 and 4 are "cup"
  const auto loss = [&](const NetworkParameters<double>& n) {
    NetworkTape<double> tape;
    MatrixD d;
    return L1Loss(NetworkForward(n, graph, nodes, edges, &tape), target, mask, &d);
  };
  NetworkTape<double> tape;
  MatrixD d_out;
  L1Loss(NetworkForward(network, graph, nodes, edges, &tape), target, mask, &d_out);
  NetworkParameters<double> grad = network.ZerosLike();
  NetworkBackward(network, graph, tape, d_out, &grad);
  // The L1 loss is smooth away from zero residuals, which random targets avoid; step 1e-6,
  // stated tolerance 1e-6 relative (or absolute below 1).
  double worst = 0;
  const auto check = [&](auto* block, const auto& analytic) {
    for (int i = 0; i < block->size(); ++i) {
      const double saved = block->data()[i];
      block->data()[i] = saved + 1e-6;
      const double plus = loss(network);
      block->data()[i] = saved - 1e-6;
      const double minus = loss(network);
      block->data()[i] = saved;
      const double numeric = (plus - minus) / 2e-6;
      worst = std::max(worst, std::abs(numeric - analytic.data()[i]) / std::max(1.0, std::abs(numeric)));
    }
  };
  const auto check_mlp = [&](MlpParameters<double>* m, const MlpParameters<double>& g) {
    for (size_t l = 0; l < m->weight.size(); ++l) check(&m->weight[l], g.weight[l]), check(&m->bias[l], g.bias[l]);
    if (m->norm_scale.size() > 0) check(&m->norm_scale, g.norm_scale), check(&m->norm_shift, g.norm_shift);
  };
  check_mlp(&network.node_encoder, grad.node_encoder);
  check_mlp(&network.edge_encoder, grad.edge_encoder);
  for (int k = 0; k < shape.K; ++k)
    check_mlp(&network.edge_update[k], grad.edge_update[k]), check_mlp(&network.node_update[k], grad.node_update[k]);
  check_mlp(&network.decoder, grad.decoder);
  EXPECT_LT(worst, 1e-6);
}

// The network as written in the paper and in PyTorch: concatenated messages through the
// whole edge MLP, sums at the receiver, one matrix per block. NetworkForward computes the
// edge MLP's first layer from per-node projections instead; the two must agree.
MatrixD ConcatenatedForward(const NetworkParameters<double>& network, const Graph& graph, const MatrixD& nodes,
                            const MatrixD& edges) {
  MlpTape<double> tape;
  MatrixD v = MlpForward(network.node_encoder, nodes, &tape);
  MatrixD e = MlpForward(network.edge_encoder, edges, &tape);
  const Eigen::Index L = v.cols();
  for (size_t k = 0; k < network.edge_update.size(); ++k) {
    MatrixD message(e.rows(), 3 * L);
    for (Eigen::Index j = 0; j < e.rows(); ++j) {
      message.row(j) << e.row(j), v.row(graph.receivers[j]), v.row(graph.senders[j]);
    }
    const MatrixD delta = MlpForward(network.edge_update[k], message, &tape);
    MatrixD node_in(v.rows(), 2 * L);
    node_in << v, MatrixD::Zero(v.rows(), L);
    for (Eigen::Index j = 0; j < e.rows(); ++j) node_in.row(graph.receivers[j]).tail(L) += delta.row(j);
    v += MlpForward(network.node_update[k], node_in, &tape);
    e += delta;
  }
  return MlpForward(network.decoder, v, &tape);
}

TEST(NetworkTest, SplitFirstLayerEqualsTheConcatenatedMessageNetwork) {
  std::mt19937_64 generator(8);
  NetworkShape shape;
  shape.node_in = 9, shape.latent = 12, shape.hidden = 10, shape.K = 3;
  const NetworkParameters<double> network = MakeNetwork(shape, &generator).Cast<double>();
  // More rows than one tile, receivers in no particular order, repeated pairs.
  Graph graph;
  graph.nodes = 300;
  std::uniform_int_distribution<int> node(0, graph.nodes - 1);
  for (int j = 0; j < 2000; ++j) graph.senders.push_back(node(generator)), graph.receivers.push_back(node(generator));
  const MatrixD nodes = Random(graph.nodes, shape.node_in, &generator);
  const MatrixD edges = Random(2000, shape.edge_in, &generator);
  NetworkTape<double> tape;
  const MatrixD split = NetworkForward(network, graph, nodes, edges, &tape);
  const MatrixD reference = ConcatenatedForward(network, graph, nodes, edges);
  EXPECT_LT((split - reference).cwiseAbs().maxCoeff(), 1e-12 * reference.cwiseAbs().maxCoeff());
  // Without a tape (rollouts) the result is the same bits.
  const MatrixD untaped = NetworkForward(network, graph, nodes, edges, static_cast<NetworkTape<double>*>(nullptr));
  EXPECT_EQ((untaped - split).cwiseAbs().maxCoeff(), 0.0);
}

TEST(NetworkTest, TwoThreadsGiveTheSameForwardAsOneAndTheSameGradientToRounding) {
  std::mt19937_64 generator(9);
  NetworkShape shape;
  shape.node_in = 9, shape.latent = 16, shape.hidden = 16, shape.K = 2;
  const NetworkParameters<float> network = MakeNetwork(shape, &generator);
  Graph graph;
  graph.nodes = 500;
  std::uniform_int_distribution<int> node(0, graph.nodes - 1);
  for (int j = 0; j < 3000; ++j) graph.senders.push_back(node(generator)), graph.receivers.push_back(node(generator));
  const MatrixRows<float> nodes = Random(graph.nodes, shape.node_in, &generator).cast<float>();
  const MatrixRows<float> edges = Random(3000, shape.edge_in, &generator).cast<float>();
  SetThreadCount(1);
  const MatrixRows<float> one = NetworkForward(network, graph, nodes, edges, static_cast<NetworkTape<float>*>(nullptr));
  SetThreadCount(2);
  const MatrixRows<float> two = NetworkForward(network, graph, nodes, edges, static_cast<NetworkTape<float>*>(nullptr));
  SetThreadCount(1);
  // Each row is computed by one thread in the same order: the forward pass does not depend
  // on the thread count at all.
  EXPECT_EQ((one - two).cwiseAbs().maxCoeff(), 0.0f);
  // The backward pass sums per-thread partial gradients over several tiles of nodes and of
  // edges: the same gradient up to float rounding of the summation order.
  const MatrixRows<float> d_out = Random(graph.nodes, 3, &generator).cast<float>();
  NetworkParameters<float> grad[2] = {network.ZerosLike(), network.ZerosLike()};
  for (int threads : {1, 2}) {
    SetThreadCount(threads);
    NetworkTape<float> tape;
    NetworkForward(network, graph, nodes, edges, &tape);
    NetworkBackward(network, graph, tape, d_out, &grad[threads - 1]);
  }
  SetThreadCount(1);
  const auto relative = [](const MatrixRows<float>& a, const MatrixRows<float>& b) {
    return (a - b).norm() / b.norm();
  };
  EXPECT_LT(relative(grad[1].edge_update[0].weight[0], grad[0].edge_update[0].weight[0]), 1e-5);
  EXPECT_LT(relative(grad[1].node_update[1].weight[0], grad[0].node_update[1].weight[0]), 1e-5);
  EXPECT_LT(relative(grad[1].edge_encoder.weight[1], grad[0].edge_encoder.weight[1]), 1e-5);
  EXPECT_LT(relative(grad[1].node_encoder.weight[0], grad[0].node_encoder.weight[0]), 1e-5);
}

// Every tensor of two networks of one shape, in pairs: fn(name, a, b) on float copies.
template <class A, class B, class Fn>
void ForEachTensorPair(const NetworkParameters<A>& a, const NetworkParameters<B>& b, Fn&& fn) {
  const auto mlp = [&](const std::string& name, const MlpParameters<A>& x, const MlpParameters<B>& y) {
    for (size_t l = 0; l < x.weight.size(); ++l) {
      fn(name + ".weight" + std::to_string(l), x.weight[l].template cast<double>().eval(),
         y.weight[l].template cast<double>().eval());
      fn(name + ".bias" + std::to_string(l), MatrixD(x.bias[l].template cast<double>().transpose()),
         MatrixD(y.bias[l].template cast<double>().transpose()));
    }
    if (x.norm_scale.size() > 0) {
      fn(name + ".norm_scale", MatrixD(x.norm_scale.template cast<double>().transpose()),
         MatrixD(y.norm_scale.template cast<double>().transpose()));
    }
  };
  mlp("node_encoder", a.node_encoder, b.node_encoder);
  mlp("edge_encoder", a.edge_encoder, b.edge_encoder);
  mlp("decoder", a.decoder, b.decoder);
  for (size_t k = 0; k < a.edge_update.size(); ++k) {
    mlp("edge_update" + std::to_string(k), a.edge_update[k], b.edge_update[k]);
    mlp("node_update" + std::to_string(k), a.node_update[k], b.node_update[k]);
  }
}

// bf16 products (operands rounded to 8 significant bits, unit roundoff u = 2^-9) against the
// network in double: the output's error is bf16's, a few u per layer over the 3 K + 9 Linear
// layers in a row (here 18), and well above float32's. The gradients pass back through
// LayerNorms that cancel most of each row: their relative errors reach 10-20 %, as
// PyTorch's bf16 autocast's do on such a network (tests/oracle/gns_torch_oracle.py measures
// grain's against it: the same mean). Forward rows are the same bits at any thread count.
TEST(NetworkTest, Bf16ProductsGiveTheDoubleNetworksOutputAndGradientsToBf16Rounding) {
  // Skipped only on a CPU without the units; on one with them the kernel must be usable.
  if (!bf16::CpuHasBf16Units()) GTEST_SKIP() << "this CPU has no AVX512-BF16: " << bf16::Unavailable();
  ASSERT_TRUE(bf16::Available()) << bf16::Unavailable();
  std::mt19937_64 generator(21);
  NetworkShape shape;
  shape.node_in = 11, shape.latent = 48, shape.hidden = 48, shape.K = 3;
  const NetworkParameters<float> network = MakeNetwork(shape, &generator);
  Graph graph;
  graph.nodes = 300;  // three tiles of nodes, the last partial
  std::uniform_int_distribution<int> node(0, graph.nodes - 1);
  for (int j = 0; j < 2000; ++j) graph.senders.push_back(node(generator)), graph.receivers.push_back(node(generator));
  const MatrixD nodes = Random(graph.nodes, shape.node_in, &generator), edges = Random(2000, shape.edge_in, &generator);
  const MatrixD d_out = Random(graph.nodes, 3, &generator);
  const NetworkParameters<double> exact = network.Cast<double>();
  NetworkTape<double> tape_d;
  const MatrixD out_d = NetworkForward(exact, graph, nodes, edges, &tape_d);
  NetworkParameters<double> grad_d = exact.ZerosLike();
  NetworkBackward(exact, graph, tape_d, d_out, &grad_d);

  const NetworkPack pack = PackNetwork(network, true);
  const auto run = [&](const NetworkPack* p, NetworkParameters<float>* grad) {
    NetworkTape<float> tape;
    const MatrixRows<float> out =
        NetworkForward(network, graph, nodes.cast<float>().eval(), edges.cast<float>().eval(), &tape, p);
    NetworkBackward(network, graph, tape, d_out.cast<float>().eval(), grad, p);
    return out;
  };
  NetworkParameters<float> grad_32 = network.ZerosLike(), grad_16 = network.ZerosLike();
  const MatrixD out_32 = run(nullptr, &grad_32).cast<double>(), out_16 = run(&pack, &grad_16).cast<double>();
  const auto relative = [](const MatrixD& a, const MatrixD& b) { return (a - b).norm() / b.norm(); };
  const double e32 = relative(out_32, out_d), e16 = relative(out_16, out_d);
  EXPECT_LT(e16, 2e-2) << "float32 " << e32;
  EXPECT_GT(e16, 10 * e32) << "the bf16 products were not used";
  double worst = 0, worst_32 = 0;
  std::string worst_name;
  ForEachTensorPair(grad_16, grad_d, [&](const std::string& name, const MatrixD& g16, const MatrixD& gd) {
    const double e = relative(g16, gd);
    if (e > worst) worst = e, worst_name = name;
  });
  ForEachTensorPair(grad_32, grad_d, [&](const std::string&, const MatrixD& g32, const MatrixD& gd) {
    worst_32 = std::max(worst_32, relative(g32, gd));
  });
  EXPECT_LT(worst, 0.3) << worst_name << "; float32's worst " << worst_32;
  EXPECT_GT(worst, 10 * worst_32);

  SetThreadCount(2);
  const MatrixRows<float> two = NetworkForward(network, graph, nodes.cast<float>().eval(), edges.cast<float>().eval(),
                                               static_cast<NetworkTape<float>*>(nullptr), &pack);
  SetThreadCount(1);
  EXPECT_EQ((two.cast<double>() - out_16).cwiseAbs().maxCoeff(), 0.0);
  std::printf("bf16 output error %.2e (float32 %.2e), worst gradient %.2e on %s (float32 %.2e)\n", e16, e32, worst,
              worst_name.c_str(), worst_32);
}

TEST(NetworkTest, DefaultShapeTakesThePapersNodeInputOf25) {
  std::mt19937_64 generator(6);
  const NetworkParameters<float> network = MakeNetwork(NetworkShape{}, &generator);
  EXPECT_EQ(network.node_encoder.weight.front().cols(), 25);
  EXPECT_EQ(network.edge_update.size(), 10u);
  EXPECT_EQ(network.decoder.norm_scale.size(), 0);                   // no LayerNorm on the decoder
  EXPECT_EQ(network.edge_update[0].weight.front().cols(), 3 * 128);  // [edge, receiver, sender]
}

}  // namespace
}  // namespace grain
