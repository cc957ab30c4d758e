#pragma once
// The GNS's multilayer perceptrons (REFERENCE.md, "MLPs"): Linear layers with ReLU between
// them and an optional LayerNorm at the end, over a batch of rows, with a hand-written
// backward pass. Templated on the scalar: float for training, double for gradient checks.
#include <random>
#include <vector>

#include <Eigen/Core>

namespace grain {

template <class T>
using MatrixRows = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;  // [rows, width]

template <class T>
struct MlpParameters {
  std::vector<MatrixRows<T>> weight;                  // per layer [out, in]
  std::vector<Eigen::Matrix<T, Eigen::Dynamic, 1>> bias;  // per layer [out]
  Eigen::Matrix<T, Eigen::Dynamic, 1> norm_scale;     // [out] LayerNorm gamma (empty: no norm)
  Eigen::Matrix<T, Eigen::Dynamic, 1> norm_shift;     // [out] LayerNorm beta

  // Same shapes, all zero (for gradients).
  MlpParameters ZerosLike() const;
  template <class U>
  MlpParameters<U> Cast() const;
};

// What the forward pass keeps for the backward pass.
template <class T>
struct MlpTape {
  std::vector<MatrixRows<T>> inputs;  // the input of each layer (after the previous ReLU)
  std::vector<MatrixRows<T>> pre;     // each layer's output before its ReLU
  MatrixRows<T> normalized;           // LayerNorm's (x - mean) / std
  Eigen::Matrix<T, Eigen::Dynamic, 1> inverse_std;  // [rows]
};

// `sizes` = {in, hidden..., out}; weights drawn from U(-1/sqrt(in), 1/sqrt(in)) as
// PyTorch's Linear default, biases likewise; LayerNorm (gamma 1, beta 0) when `layer_norm`.
MlpParameters<float> MakeMlp(const std::vector<int>& sizes, bool layer_norm, std::mt19937_64* generator);

// y = MLP(x). Requires: x.cols() == the first layer's input width.
template <class T>
MatrixRows<T> MlpForward(const MlpParameters<T>& mlp, const MatrixRows<T>& x, MlpTape<T>* tape);

// Given dL/dy, adds dL/dparameters to *grad and returns dL/dx.
template <class T>
MatrixRows<T> MlpBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, const MatrixRows<T>& dy,
                          MlpParameters<T>* grad);

constexpr double kLayerNormEpsilon = 1e-5;  // PyTorch's default

}  // namespace grain
