#include "models/gns/network.h"

#include "common/error.h"
#include "models/gns/tiles.h"

namespace grain {
namespace {

std::vector<int> Sizes(int in, const NetworkShape& shape, int out) {
  std::vector<int> sizes = {in};
  for (int layer = 0; layer < shape.hidden_layers; ++layer) sizes.push_back(shape.hidden);
  sizes.push_back(out);
  return sizes;
}

}  // namespace

template <class T>
NetworkParameters<T> NetworkParameters<T>::ZerosLike() const {
  NetworkParameters<T> zeros;
  zeros.node_encoder = node_encoder.ZerosLike();
  zeros.edge_encoder = edge_encoder.ZerosLike();
  zeros.decoder = decoder.ZerosLike();
  for (const auto& m : edge_update) zeros.edge_update.push_back(m.ZerosLike());
  for (const auto& m : node_update) zeros.node_update.push_back(m.ZerosLike());
  return zeros;
}

template <class T>
void NetworkParameters<T>::Scale(T factor) {
  node_encoder.Scale(factor);
  edge_encoder.Scale(factor);
  decoder.Scale(factor);
  for (auto& m : edge_update) m.Scale(factor);
  for (auto& m : node_update) m.Scale(factor);
}

template <class T>
double NetworkParameters<T>::SquaredNorm() const {
  double sum = node_encoder.SquaredNorm() + edge_encoder.SquaredNorm() + decoder.SquaredNorm();
  for (const auto& m : edge_update) sum += m.SquaredNorm();
  for (const auto& m : node_update) sum += m.SquaredNorm();
  return sum;
}

template <class T>
template <class U>
NetworkParameters<U> NetworkParameters<T>::Cast() const {
  NetworkParameters<U> out;
  out.node_encoder = node_encoder.template Cast<U>();
  out.edge_encoder = edge_encoder.template Cast<U>();
  out.decoder = decoder.template Cast<U>();
  for (const auto& m : edge_update) out.edge_update.push_back(m.template Cast<U>());
  for (const auto& m : node_update) out.node_update.push_back(m.template Cast<U>());
  return out;
}

NetworkParameters<float> MakeNetwork(const NetworkShape& shape, std::mt19937_64* generator) {
  NetworkParameters<float> network;
  network.node_encoder = MakeMlp(Sizes(shape.node_in, shape, shape.latent), true, generator);
  network.edge_encoder = MakeMlp(Sizes(shape.edge_in, shape, shape.latent), true, generator);
  for (int k = 0; k < shape.K; ++k) {
    network.edge_update.push_back(MakeMlp(Sizes(3 * shape.latent, shape, shape.latent), true, generator));
    network.node_update.push_back(MakeMlp(Sizes(2 * shape.latent, shape, shape.latent), true, generator));
  }
  network.decoder = MakeMlp(Sizes(shape.latent, shape, shape.out), false, generator);
  return network;
}

NetworkPack PackNetwork(const NetworkParameters<float>& network, bool backward) {
  NetworkPack pack;
  pack.node_encoder = bf16::PackMlp(network.node_encoder, 1, backward);
  pack.edge_encoder = bf16::PackMlp(network.edge_encoder, 1, backward);
  pack.decoder = bf16::PackMlp(network.decoder, 1, backward);
  for (const auto& m : network.edge_update) pack.edge_update.push_back(bf16::PackMlp(m, 3, backward));
  for (const auto& m : network.node_update) pack.node_update.push_back(bf16::PackMlp(m, 2, backward));
  return pack;
}

GraphIndex::GraphIndex(const Graph& graph)
    : receiver_start(graph.nodes + 1, 0),
      sender_start(graph.nodes + 1, 0),
      by_receiver(graph.edges()),
      by_sender(graph.edges()) {
  for (size_t e = 0; e < graph.edges(); ++e) {
    ++receiver_start[graph.receivers[e] + 1];
    ++sender_start[graph.senders[e] + 1];
  }
  for (int i = 0; i < graph.nodes; ++i) {
    receiver_start[i + 1] += receiver_start[i];
    sender_start[i + 1] += sender_start[i];
  }
  std::vector<int> next_receiver(receiver_start.begin(), receiver_start.end() - 1);
  std::vector<int> next_sender(sender_start.begin(), sender_start.end() - 1);
  for (size_t e = 0; e < graph.edges(); ++e) {
    by_receiver[next_receiver[graph.receivers[e]]++] = static_cast<int>(e);
    by_sender[next_sender[graph.senders[e]]++] = static_cast<int>(e);
  }
}

double NetworkForwardFlops(const NetworkShape& s, double n, double e) {
  const double h = s.hidden, l = s.latent;
  const auto mlp = [&](double rows, double in, double out) {
    return rows * (in * h + (s.hidden_layers - 1) * h * h + h * out);
  };
  double macs = mlp(n, s.node_in, l) + mlp(e, s.edge_in, l) + mlp(n, l, s.out);
  macs += s.K * (mlp(e, l, l) + 2 * n * l * h + mlp(n, 2 * l, l));
  return 2 * macs;
}

template <class T>
MatrixRows<T> NetworkForward(const NetworkParameters<T>& network, const Graph& graph,
                             const MatrixRows<T>& node_features, const MatrixRows<T>& edge_features,
                             NetworkTape<T>* tape, const NetworkPack* pack) {
  GRAIN_CHECK(node_features.rows() == graph.nodes && edge_features.rows() == static_cast<Eigen::Index>(graph.edges()));
  NetworkTape<T> local;
  const bool keep = tape != nullptr;
  if (!keep) tape = &local;
  const size_t K = network.edge_update.size();
  tape->index = GraphIndex(graph);
  const GraphIndex& index = tape->index;
  tape->edge_update.resize(keep ? K : 1);
  tape->node_update.resize(keep ? K : 1);
  tape->aggregate.resize(keep ? K : 1);
  tape->nodes.assign(
      1, MlpForward(network.node_encoder, node_features, &tape->node_encoder, pack ? &pack->node_encoder : nullptr));
  tape->edges.assign(
      1, MlpForward(network.edge_encoder, edge_features, &tape->edge_encoder, pack ? &pack->edge_encoder : nullptr));
  const Eigen::Index N = graph.nodes, E = static_cast<Eigen::Index>(graph.edges());
  const Eigen::Index latent = tape->nodes[0].cols();
  MatrixRows<T> delta(E, latent);
  for (size_t k = 0; k < K; ++k) {
    const size_t slot = keep ? k : 0;
    const MlpParameters<T>& edge_mlp = network.edge_update[k];
    const MlpParameters<T>& node_mlp = network.node_update[k];
    const bf16::MlpPack* edge_pack = pack ? &pack->edge_update[k] : nullptr;
    const bf16::MlpPack* node_pack = pack ? &pack->node_update[k] : nullptr;
    // The bf16 packing of block b of a first layer (null in T).
    const auto first_edge = [&](int b) { return edge_pack ? &edge_pack->forward[0][b] : nullptr; };
    const auto first_node = [&](int b) { return node_pack ? &node_pack->forward[0][b] : nullptr; };
    MlpTape<T>& edge_tape = tape->edge_update[slot];
    MlpTape<T>& node_tape = tape->node_update[slot];
    MatrixRows<T>& aggregate = tape->aggregate[slot];
    edge_tape.Resize(edge_mlp, E);
    node_tape.Resize(node_mlp, N);
    aggregate.resize(N, latent);
    const MatrixRows<T>& v = tape->nodes.back();
    const MatrixRows<T>& e = tape->edges.back();
    const Eigen::Index hidden = edge_mlp.weight[0].rows();
    MatrixRows<T> from_receiver(N, hidden), from_sender(N, hidden);
    ForEachTile(N, [&](Eigen::Index row, Eigen::Index n, int) {
      MultiplyInto<T>(v.middleRows(row, n), edge_mlp.weight[0].middleCols(latent, latent).transpose(), first_edge(1),
                      from_receiver.middleRows(row, n), false);
      MultiplyInto<T>(v.middleRows(row, n), edge_mlp.weight[0].rightCols(latent).transpose(), first_edge(2),
                      from_sender.middleRows(row, n), false);
    });
    MatrixRows<T> e_next(E, latent);
    ForEachTile(E, [&](Eigen::Index row, Eigen::Index n, int) {
      auto first = edge_tape.hidden[0].middleRows(row, n);
      MultiplyInto<T>(e.middleRows(row, n), edge_mlp.weight[0].leftCols(latent).transpose(), first_edge(0), first,
                      false);
      for (Eigen::Index j = 0; j < n; ++j) {
        first.row(j) += from_receiver.row(graph.receivers[row + j]) + from_sender.row(graph.senders[row + j]);
      }
      MlpTileForward(edge_mlp, row, n, &edge_tape, delta.middleRows(row, n), edge_pack);
      e_next.middleRows(row, n) = e.middleRows(row, n) + delta.middleRows(row, n);
    });
    MatrixRows<T> v_next(N, latent);
    ForEachTile(N, [&](Eigen::Index row, Eigen::Index n, int) {
      for (Eigen::Index i = row; i < row + n; ++i) {
        aggregate.row(i).setZero();
        for (int j = index.receiver_start[i]; j < index.receiver_start[i + 1]; ++j) {
          aggregate.row(i) += delta.row(index.by_receiver[j]);
        }
      }
      auto first = node_tape.hidden[0].middleRows(row, n);
      MultiplyInto<T>(v.middleRows(row, n), node_mlp.weight[0].leftCols(latent).transpose(), first_node(0), first,
                      false);
      MultiplyInto<T>(aggregate.middleRows(row, n), node_mlp.weight[0].rightCols(latent).transpose(), first_node(1),
                      first, true);
      MlpTileForward(node_mlp, row, n, &node_tape, v_next.middleRows(row, n), node_pack);
      v_next.middleRows(row, n) += v.middleRows(row, n);
    });
    if (keep) {
      tape->edges.push_back(std::move(e_next));
      tape->nodes.push_back(std::move(v_next));
    } else {
      tape->edges.back() = std::move(e_next);
      tape->nodes.back() = std::move(v_next);
    }
  }
  return MlpForward(network.decoder, tape->nodes.back(), &tape->decoder, pack ? &pack->decoder : nullptr);
}

template <class T>
void NetworkBackward(const NetworkParameters<T>& network, const Graph& graph, const NetworkTape<T>& tape,
                     const MatrixRows<T>& d_out, NetworkParameters<T>* grad, const NetworkPack* pack,
                     MatrixRows<T>* d_node_features, MatrixRows<T>* d_edge_features) {
  GRAIN_CHECK(pack == nullptr || !pack->decoder.backward.empty());  // packed for backward
  const size_t K = network.edge_update.size();
  GRAIN_CHECK(tape.edge_update.size() == K && tape.nodes.size() == K + 1);
  const GraphIndex& index = tape.index;
  MatrixRows<T> d_nodes =
      MlpBackward(network.decoder, tape.decoder, d_out, &grad->decoder, pack ? &pack->decoder : nullptr);
  const Eigen::Index N = graph.nodes, E = static_cast<Eigen::Index>(graph.edges());
  const Eigen::Index latent = d_nodes.cols();
  MatrixRows<T> d_edges = MatrixRows<T>::Zero(E, latent);
  for (size_t k = K; k-- > 0;) {
    // v' = v + node_mlp([v, agg]), agg_i = sum of delta over i's edges, e' = e + delta,
    // delta = edge_mlp([e, v[receiver], v[sender]]).
    const MlpParameters<T>& edge_mlp = network.edge_update[k];
    const MlpParameters<T>& node_mlp = network.node_update[k];
    const MatrixRows<T>& v = tape.nodes[k];
    const MatrixRows<T>& e = tape.edges[k];
    const bf16::MlpPack* edge_pack = pack ? &pack->edge_update[k] : nullptr;
    const bf16::MlpPack* node_pack = pack ? &pack->node_update[k] : nullptr;
    const bool in_bf16 = pack != nullptr;
    // The bf16 packing (for d W) of block b of a first layer (null in T).
    const auto first_edge = [&](int b) { return edge_pack ? &edge_pack->backward[0][b] : nullptr; };
    const auto first_node = [&](int b) { return node_pack ? &node_pack->backward[0][b] : nullptr; };
    std::vector<MlpParameters<T>> node_partials = PartialGradients(node_mlp),
                                  edge_partials = PartialGradients(edge_mlp);
    MatrixRows<T> d_v(N, latent), d_aggregate(N, latent);
    ForEachTile(N, [&](Eigen::Index row, Eigen::Index n, int thread) {
      MatrixRows<T> d_first(n, node_mlp.weight[0].rows());
      MlpParameters<T>& partial = node_partials[thread];
      MlpTileBackward(node_mlp, tape.node_update[k], row, n, d_nodes.middleRows(row, n), &partial, d_first, node_pack);
      AddWeightGradient<T>(d_first, v.middleRows(row, n), in_bf16, partial.weight[0].leftCols(latent));
      AddWeightGradient<T>(d_first, tape.aggregate[k].middleRows(row, n), in_bf16, partial.weight[0].rightCols(latent));
      d_v.middleRows(row, n) = d_nodes.middleRows(row, n);
      MultiplyInto<T>(d_first, node_mlp.weight[0].leftCols(latent), first_node(0), d_v.middleRows(row, n), true);
      MultiplyInto<T>(d_first, node_mlp.weight[0].rightCols(latent), first_node(1), d_aggregate.middleRows(row, n),
                      false);
    });
    const Eigen::Index hidden = edge_mlp.weight[0].rows();
    MatrixRows<T> d_first_edge(E, hidden);
    ForEachTile(E, [&](Eigen::Index row, Eigen::Index n, int thread) {
      MatrixRows<T> d_delta = d_edges.middleRows(row, n);
      for (Eigen::Index j = 0; j < n; ++j) d_delta.row(j) += d_aggregate.row(graph.receivers[row + j]);
      auto d_first = d_first_edge.middleRows(row, n);
      MlpParameters<T>& partial = edge_partials[thread];
      MlpTileBackward(edge_mlp, tape.edge_update[k], row, n, d_delta, &partial, d_first, edge_pack);
      AddWeightGradient<T>(d_first, e.middleRows(row, n), in_bf16, partial.weight[0].leftCols(latent));
      MultiplyInto<T>(d_first, edge_mlp.weight[0].leftCols(latent), first_edge(0), d_edges.middleRows(row, n), true);
    });
    ForEachTile(N, [&](Eigen::Index row, Eigen::Index n, int thread) {
      MatrixRows<T> d_receiver = MatrixRows<T>::Zero(n, hidden), d_sender = MatrixRows<T>::Zero(n, hidden);
      for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Index node = row + i;
        for (int j = index.receiver_start[node]; j < index.receiver_start[node + 1]; ++j) {
          d_receiver.row(i) += d_first_edge.row(index.by_receiver[j]);
        }
        for (int j = index.sender_start[node]; j < index.sender_start[node + 1]; ++j) {
          d_sender.row(i) += d_first_edge.row(index.by_sender[j]);
        }
      }
      MlpParameters<T>& partial = edge_partials[thread];
      AddWeightGradient<T>(d_receiver, v.middleRows(row, n), in_bf16, partial.weight[0].middleCols(latent, latent));
      AddWeightGradient<T>(d_sender, v.middleRows(row, n), in_bf16, partial.weight[0].rightCols(latent));
      MultiplyInto<T>(d_receiver, edge_mlp.weight[0].middleCols(latent, latent), first_edge(1), d_v.middleRows(row, n),
                      true);
      MultiplyInto<T>(d_sender, edge_mlp.weight[0].rightCols(latent), first_edge(2), d_v.middleRows(row, n), true);
    });
    SumPartials(node_partials, &grad->node_update[k]);
    SumPartials(edge_partials, &grad->edge_update[k]);
    d_nodes = std::move(d_v);
  }
  MatrixRows<T> d_node_in = MlpBackward(network.node_encoder, tape.node_encoder, d_nodes, &grad->node_encoder,
                                        pack ? &pack->node_encoder : nullptr);
  MatrixRows<T> d_edge_in = MlpBackward(network.edge_encoder, tape.edge_encoder, d_edges, &grad->edge_encoder,
                                        pack ? &pack->edge_encoder : nullptr);
  if (d_node_features) *d_node_features = std::move(d_node_in);
  if (d_edge_features) *d_edge_features = std::move(d_edge_in);
}

template struct NetworkParameters<float>;
template struct NetworkParameters<double>;
template NetworkParameters<double> NetworkParameters<float>::Cast<double>() const;
template MatrixRows<float> NetworkForward(const NetworkParameters<float>&, const Graph&, const MatrixRows<float>&,
                                          const MatrixRows<float>&, NetworkTape<float>*, const NetworkPack*);
template MatrixRows<double> NetworkForward(const NetworkParameters<double>&, const Graph&, const MatrixRows<double>&,
                                           const MatrixRows<double>&, NetworkTape<double>*, const NetworkPack*);
template void NetworkBackward(const NetworkParameters<float>&, const Graph&, const NetworkTape<float>&,
                              const MatrixRows<float>&, NetworkParameters<float>*, const NetworkPack*,
                              MatrixRows<float>*, MatrixRows<float>*);
template void NetworkBackward(const NetworkParameters<double>&, const Graph&, const NetworkTape<double>&,
                              const MatrixRows<double>&, NetworkParameters<double>*, const NetworkPack*,
                              MatrixRows<double>*, MatrixRows<double>*);

}  // namespace grain
