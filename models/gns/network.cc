#include "models/gns/network.h"

#include "common/error.h"

namespace grain {
namespace {

template <class T>
MatrixRows<T> Gather(const MatrixRows<T>& rows, const std::vector<int>& index) {
  MatrixRows<T> out(static_cast<Eigen::Index>(index.size()), rows.cols());
  for (size_t e = 0; e < index.size(); ++e) out.row(static_cast<Eigen::Index>(e)) = rows.row(index[e]);
  return out;
}

template <class T>
void ScatterAdd(const MatrixRows<T>& rows, const std::vector<int>& index, MatrixRows<T>* out) {
  for (size_t e = 0; e < index.size(); ++e) out->row(index[e]) += rows.row(static_cast<Eigen::Index>(e));
}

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

template <class T>
MatrixRows<T> NetworkForward(const NetworkParameters<T>& network, const Graph& graph, const MatrixRows<T>& node_features,
                             const MatrixRows<T>& edge_features, NetworkTape<T>* tape) {
  GRAIN_CHECK(node_features.rows() == graph.nodes && edge_features.rows() == static_cast<Eigen::Index>(graph.edges()));
  const size_t K = network.edge_update.size();
  tape->edge_update.resize(K);
  tape->node_update.resize(K);
  tape->nodes.assign(1, MlpForward(network.node_encoder, node_features, &tape->node_encoder));
  tape->edges.assign(1, MlpForward(network.edge_encoder, edge_features, &tape->edge_encoder));
  const Eigen::Index latent = tape->nodes[0].cols();
  for (size_t k = 0; k < K; ++k) {
    const MatrixRows<T>& v = tape->nodes[k];
    const MatrixRows<T>& e = tape->edges[k];
    MatrixRows<T> message(e.rows(), 3 * latent);
    message << e, Gather(v, graph.receivers), Gather(v, graph.senders);
    const MatrixRows<T> edge_delta = MlpForward(network.edge_update[k], message, &tape->edge_update[k]);
    MatrixRows<T> aggregate = MatrixRows<T>::Zero(v.rows(), latent);
    ScatterAdd(edge_delta, graph.receivers, &aggregate);
    MatrixRows<T> node_in(v.rows(), 2 * latent);
    node_in << v, aggregate;
    const MatrixRows<T> node_delta = MlpForward(network.node_update[k], node_in, &tape->node_update[k]);
    tape->edges.push_back(e + edge_delta);
    tape->nodes.push_back(v + node_delta);
  }
  return MlpForward(network.decoder, tape->nodes.back(), &tape->decoder);
}

template <class T>
void NetworkBackward(const NetworkParameters<T>& network, const Graph& graph, const NetworkTape<T>& tape,
                     const MatrixRows<T>& d_out, NetworkParameters<T>* grad) {
  const size_t K = network.edge_update.size();
  MatrixRows<T> d_nodes = MlpBackward(network.decoder, tape.decoder, d_out, &grad->decoder);
  MatrixRows<T> d_edges = MatrixRows<T>::Zero(tape.edges.back().rows(), tape.edges.back().cols());
  const Eigen::Index latent = d_nodes.cols();
  for (size_t k = K; k-- > 0;) {
    // v' = v + node_mlp([v, agg]); agg = scatter(edge_delta); e' = e + edge_delta;
    // edge_delta = edge_mlp([e, v[recv], v[send]]).
    const MatrixRows<T> d_node_in = MlpBackward(network.node_update[k], tape.node_update[k], d_nodes, &grad->node_update[k]);
    MatrixRows<T> d_v = d_nodes + d_node_in.leftCols(latent);
    const MatrixRows<T> d_aggregate = d_node_in.rightCols(latent);
    const MatrixRows<T> d_edge_delta = d_edges + Gather(d_aggregate, graph.receivers);
    const MatrixRows<T> d_message = MlpBackward(network.edge_update[k], tape.edge_update[k], d_edge_delta, &grad->edge_update[k]);
    d_edges = d_edges + d_message.leftCols(latent);
    ScatterAdd(MatrixRows<T>(d_message.middleCols(latent, latent)), graph.receivers, &d_v);
    ScatterAdd(MatrixRows<T>(d_message.rightCols(latent)), graph.senders, &d_v);
    d_nodes = d_v;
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
