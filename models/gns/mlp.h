#pragma once
// The GNS's multilayer perceptrons (docs/reference.md, "Network"): Linear layers with ReLU between
// them and an optional LayerNorm at the end, over a batch of rows, with a hand-written
// backward pass. Templated on the scalar: float for training, double for gradient checks.
//
// The passes run on tiles of kTileRows rows so that a tile's activations stay in cache, and
// the tiles are shared among the OpenMP threads. The tile functions let the network compute
// a first layer itself (the edge update's split projections, network.cc); MlpForward and
// MlpBackward are the whole MLP on a matrix of inputs.
#include <random>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

namespace grain {
namespace bf16 {
struct MlpPack;  // bf16.h
}

template <class T>
using MatrixRows = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;  // [rows, width]
template <class T>
using RowsRef = Eigen::Ref<MatrixRows<T>>;
template <class T>
using ConstRowsRef = Eigen::Ref<const MatrixRows<T>>;

constexpr Eigen::Index kTileRows = 128;

template <class T>
struct MlpParameters {
  std::vector<MatrixRows<T>> weight;                      // per layer [out, in]
  std::vector<Eigen::Matrix<T, Eigen::Dynamic, 1>> bias;  // per layer [out]
  Eigen::Matrix<T, Eigen::Dynamic, 1> norm_scale;         // [out] LayerNorm gamma (empty: no norm)
  Eigen::Matrix<T, Eigen::Dynamic, 1> norm_shift;         // [out] LayerNorm beta

  // Same shapes, all zero (for gradients).
  MlpParameters ZerosLike() const;
  template <class U>
  MlpParameters<U> Cast() const;
  // *this += other (same shapes).
  void Add(const MlpParameters& other);
  void Scale(T factor);
  // The sum of the squares of every parameter, accumulated in double.
  double SquaredNorm() const;
  int OutputWidth() const { return static_cast<int>(weight.back().rows()); }
};

// What the forward pass keeps for the backward pass, one row per input row.
template <class T>
struct MlpTape {
  MatrixRows<T> input;                              // the MLP's input (MlpForward only)
  std::vector<MatrixRows<T>> hidden;                // each hidden layer's output after its ReLU
  MatrixRows<T> normalized;                         // LayerNorm's (x - mean) / std
  Eigen::Matrix<T, Eigen::Dynamic, 1> inverse_std;  // [rows]
  // Sizes every matrix for `rows` rows of `mlp` (keeps the storage when it fits).
  void Resize(const MlpParameters<T>& mlp, Eigen::Index rows);
};

// `sizes` = {in, hidden..., out}; weights drawn from U(-1/sqrt(in), 1/sqrt(in)) as
// PyTorch's Linear default, biases likewise; LayerNorm (gamma 1, beta 0) when `layer_norm`.
// Requires: at least one hidden layer.
MlpParameters<float> MakeMlp(const std::vector<int>& sizes, bool layer_norm, std::mt19937_64* generator);

// y = MLP(x). Requires: x.cols() == the first layer's input width. With `pack` (float only:
// this MLP's weights packed by bf16::PackMlp, with one first-layer block), every Linear's
// product runs in bf16 (bf16.h); without, in T.
template <class T>
MatrixRows<T> MlpForward(const MlpParameters<T>& mlp, const MatrixRows<T>& x, MlpTape<T>* tape,
                         const bf16::MlpPack* pack = nullptr);

// Given dL/dy, adds dL/dparameters to *grad and returns dL/dx (`pack` packed for backward).
template <class T>
MatrixRows<T> MlpBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, const MatrixRows<T>& dy,
                          MlpParameters<T>* grad, const bf16::MlpPack* pack = nullptr);

// One tile: on entry tape->hidden[0] rows [row, row + n) hold x W0^T (no bias); runs the
// bias, the ReLU, the later layers and the norm, writing the tape's rows and out (n rows).
template <class T>
void MlpTileForward(const MlpParameters<T>& mlp, Eigen::Index row, Eigen::Index n, MlpTape<T>* tape,
                    std::type_identity_t<RowsRef<T>> out, const bf16::MlpPack* pack = nullptr);

// One tile's backward: given dL/dy for tape rows [row, row + n), adds the gradients of every
// parameter except the first weight to *grad and writes dL/d(x W0^T) into d_first (n rows).
template <class T>
void MlpTileBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, Eigen::Index row, Eigen::Index n,
                     std::type_identity_t<ConstRowsRef<T>> dy, MlpParameters<T>* grad,
                     std::type_identity_t<RowsRef<T>> d_first, const bf16::MlpPack* pack = nullptr);

constexpr double kLayerNormEpsilon = 1e-5;  // PyTorch's default

}  // namespace grain
