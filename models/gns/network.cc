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
                             NetworkTape<T>* tape) {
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
  tape->nodes.assign(1, MlpForward(network.node_encoder, node_features, &tape->node_encoder));
  tape->edges.assign(1, MlpForward(network.edge_encoder, edge_features, &tape->edge_encoder));
  const Eigen::Index N = graph.nodes, E = static_cast<Eigen::Index>(graph.edges());
  const Eigen::Index latent = tape->nodes[0].cols();
  MatrixRows<T> delta(E, latent);
  for (size_t k = 0; k < K; ++k) {
    const size_t slot = keep ? k : 0;
    const MlpParameters<T>& edge_mlp = network.edge_update[k];
    const MlpParameters<T>& node_mlp = network.node_update[k];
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
      from_receiver.middleRows(row, n).noalias() =
          v.middleRows(row, n) * edge_mlp.weight[0].middleCols(latent, latent).transpose();
      from_sender.middleRows(row, n).noalias() =
          v.middleRows(row, n) * edge_mlp.weight[0].rightCols(latent).transpose();
    });
    MatrixRows<T> e_next(E, latent);
    ForEachTile(E, [&](Eigen::Index row, Eigen::Index n, int) {
      auto first = edge_tape.hidden[0].middleRows(row, n);
      first.noalias() = e.middleRows(row, n) * edge_mlp.weight[0].leftCols(latent).transpose();
      for (Eigen::Index j = 0; j < n; ++j) {
        first.row(j) += from_receiver.row(graph.receivers[row + j]) + from_sender.row(graph.senders[row + j]);
      }
      MlpTileForward(edge_mlp, row, n, &edge_tape, delta.middleRows(row, n));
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
      first.noalias() = v.middleRows(row, n) * node_mlp.weight[0].leftCols(latent).transpose();
      first.noalias() += aggregate.middleRows(row, n) * node_mlp.weight[0].rightCols(latent).transpose();
      MlpTileForward(node_mlp, row, n, &node_tape, v_next.middleRows(row, n));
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
  return MlpForward(network.decoder, tape->nodes.back(), &tape->decoder);
}

template <class T>
void NetworkBackward(const NetworkParameters<T>& network, const Graph& graph, const NetworkTape<T>& tape,
                     const MatrixRows<T>& d_out, NetworkParameters<T>* grad) {
  const size_t K = network.edge_update.size();
  GRAIN_CHECK(tape.edge_update.size() == K && tape.nodes.size() == K + 1);
  const GraphIndex& index = tape.index;
  MatrixRows<T> d_nodes = MlpBackward(network.decoder, tape.decoder, d_out, &grad->decoder);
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
    std::vector<MlpParameters<T>> node_partials = PartialGradients(node_mlp),
                                  edge_partials = PartialGradients(edge_mlp);
    MatrixRows<T> d_v(N, latent), d_aggregate(N, latent);
    ForEachTile(N, [&](Eigen::Index row, Eigen::Index n, int thread) {
      MatrixRows<T> d_first(n, node_mlp.weight[0].rows());
      MlpParameters<T>& partial = node_partials[thread];
      MlpTileBackward(node_mlp, tape.node_update[k], row, n, d_nodes.middleRows(row, n), &partial, d_first);
      partial.weight[0].leftCols(latent).noalias() += d_first.transpose() * v.middleRows(row, n);
      partial.weight[0].rightCols(latent).noalias() += d_first.transpose() * tape.aggregate[k].middleRows(row, n);
      d_v.middleRows(row, n) = d_nodes.middleRows(row, n);
      d_v.middleRows(row, n).noalias() += d_first * node_mlp.weight[0].leftCols(latent);
      d_aggregate.middleRows(row, n).noalias() = d_first * node_mlp.weight[0].rightCols(latent);
    });
    const Eigen::Index hidden = edge_mlp.weight[0].rows();
    MatrixRows<T> d_first_edge(E, hidden);
    ForEachTile(E, [&](Eigen::Index row, Eigen::Index n, int thread) {
      MatrixRows<T> d_delta = d_edges.middleRows(row, n);
      for (Eigen::Index j = 0; j < n; ++j) d_delta.row(j) += d_aggregate.row(graph.receivers[row + j]);
      auto d_first = d_first_edge.middleRows(row, n);
      MlpParameters<T>& partial = edge_partials[thread];
      MlpTileBackward(edge_mlp, tape.edge_update[k], row, n, d_delta, &partial, d_first);
      partial.weight[0].leftCols(latent).noalias() += d_first.transpose() * e.middleRows(row, n);
      d_edges.middleRows(row, n).noalias() += d_first * edge_mlp.weight[0].leftCols(latent);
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
      partial.weight[0].middleCols(latent, latent).noalias() += d_receiver.transpose() * v.middleRows(row, n);
      partial.weight[0].rightCols(latent).noalias() += d_sender.transpose() * v.middleRows(row, n);
      d_v.middleRows(row, n).noalias() += d_receiver * edge_mlp.weight[0].middleCols(latent, latent);
      d_v.middleRows(row, n).noalias() += d_sender * edge_mlp.weight[0].rightCols(latent);
    });
    SumPartials(node_partials, &grad->node_update[k]);
    SumPartials(edge_partials, &grad->edge_update[k]);
    d_nodes = std::move(d_v);
  }
  MlpBackward(network.node_encoder, tape.node_encoder, d_nodes, &grad->node_encoder);
  MlpBackward(network.edge_encoder, tape.edge_encoder, d_edges, &grad->edge_encoder);
}

template struct NetworkParameters<float>;
template struct NetworkParameters<double>;
template NetworkParameters<double> NetworkParameters<float>::Cast<double>() const;
template MatrixRows<float> NetworkForward(const NetworkParameters<float>&, const Graph&, const MatrixRows<float>&,
                                          const MatrixRows<float>&, NetworkTape<float>*);
template MatrixRows<double> NetworkForward(const NetworkParameters<double>&, const Graph&, const MatrixRows<double>&,
                                           const MatrixRows<double>&, NetworkTape<double>*);
template void NetworkBackward(const NetworkParameters<float>&, const Graph&, const NetworkTape<float>&,
                              const MatrixRows<float>&, NetworkParameters<float>*);
template void NetworkBackward(const NetworkParameters<double>&, const Graph&, const NetworkTape<double>&,
                              const MatrixRows<double>&, NetworkParameters<double>*);

}  // namespace grain
