#pragma once
// The encoder-processor-decoder graph network of the GNS (Sanchez-Gonzalez et al. 2020;
// paper Sec. III-B; docs/reference.md, "Network"): node and edge encoders, K interaction-network
// blocks with their own weights and residuals on nodes and edges, sum aggregation at the
// receiver with message input [edge, receiver, sender], and a decoder to a 3-D
// acceleration. Every MLP has LayerNorm except the decoder. Hand-written backward pass.
#include <random>
#include <vector>

#include "models/gns/bf16.h"
#include "models/gns/graph.h"
#include "models/gns/mlp.h"

namespace grain {

struct NetworkShape {
  int node_in = 25;  // node feature width (C = 5 with control inputs)
  int edge_in = 4;   // edge feature width
  int latent = 128;  // latent size of nodes and edges
  int hidden = 128;  // MLP hidden width
  int hidden_layers = 2;
  int K = 10;  // message-passing steps
  int out = 3;
};

template <class T>
struct NetworkParameters {
  MlpParameters<T> node_encoder, edge_encoder, decoder;
  std::vector<MlpParameters<T>> edge_update, node_update;  // [K] each
  NetworkParameters ZerosLike() const;
  void Scale(T factor);
  // The sum of the squares of every parameter (the squared L2 norm of the whole), in double.
  double SquaredNorm() const;
  template <class U>
  NetworkParameters<U> Cast() const;
};

NetworkParameters<float> MakeNetwork(const NetworkShape& shape, std::mt19937_64* generator);

// A network's weights packed for bf16 products (bf16.h; issue 14): made once per set of weights
// (an optimiser step, a rollout), with the backward packings when `backward` (training). The
// edge update's first layer in its three blocks [e, v_receiver, v_sender], the node update's
// in its two [v, aggregate]. Requires: bf16::Available().
struct NetworkPack {
  bf16::MlpPack node_encoder, edge_encoder, decoder;
  std::vector<bf16::MlpPack> edge_update, node_update;  // [K]
};
NetworkPack PackNetwork(const NetworkParameters<float>& network, bool backward);

// The graph's edges by receiver and by sender, for aggregation without write conflicts.
struct GraphIndex {
  std::vector<int> receiver_start;  // [N + 1] by_receiver[receiver_start[i] ..] are i's edges in
  std::vector<int> sender_start;    // [N + 1] by_sender[sender_start[i] ..] are i's edges out
  std::vector<int> by_receiver;     // [E] edge ids ordered by receiver (stable)
  std::vector<int> by_sender;       // [E] edge ids ordered by sender (stable)
  explicit GraphIndex(const Graph& graph);
  GraphIndex() = default;
};

template <class T>
struct NetworkTape {
  MlpTape<T> node_encoder, edge_encoder, decoder;
  std::vector<MlpTape<T>> edge_update, node_update;  // [K]
  std::vector<MatrixRows<T>> nodes, edges;           // latents entering each block (K + 1 of each)
  std::vector<MatrixRows<T>> aggregate;              // [K] the summed messages at each receiver
  GraphIndex index;
};

// Accelerations [N, out] for the features of `graph`. With a tape, keeps what
// NetworkBackward needs; without (nullptr), keeps only the current block's latents.
// The edge update's first layer, W [e, v_receiver, v_sender] + b, is computed as
// e W_e^T + (v W_r^T)[receiver] + (v W_s^T)[sender] + b: the node projections once per
// node rather than once per edge (the same sum; network_test checks it). With `pack` (float
// only: PackNetwork of these weights) every Linear's product runs in bf16 with float32
// accumulation, and everything else in float32 as without.
template <class T>
MatrixRows<T> NetworkForward(const NetworkParameters<T>& network, const Graph& graph,
                             const MatrixRows<T>& node_features, const MatrixRows<T>& edge_features,
                             NetworkTape<T>* tape, const NetworkPack* pack = nullptr);

// Floating-point operations (2 per multiply-add) of one NetworkForward on `nodes` nodes and
// `edges` edges, the edge update's first layer counted as computed (edge part per edge,
// node parts per node). A training step's backward pass is about twice this.
double NetworkForwardFlops(const NetworkShape& shape, double nodes, double edges);

// Adds dL/dparameters to *grad, given dL/d(accelerations); in bf16 with `pack` (packed for
// backward). With `d_node_features` and `d_edge_features`, also writes dL/d(the node and
// edge features) there (the adjoint of a rollout step, unroll.h).
template <class T>
void NetworkBackward(const NetworkParameters<T>& network, const Graph& graph, const NetworkTape<T>& tape,
                     const MatrixRows<T>& d_out, NetworkParameters<T>* grad, const NetworkPack* pack = nullptr,
                     MatrixRows<T>* d_node_features = nullptr, MatrixRows<T>* d_edge_features = nullptr);

}  // namespace grain
