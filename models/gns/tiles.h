#pragma once
// Row tiles shared among the OpenMP threads (internal to models/gns). The schedule is
// static, so a given thread count always gives each thread the same tiles and the
// per-thread partial gradients sum to the same bits.
#include <omp.h>

#include <algorithm>
#include <type_traits>
#include <vector>

#include "models/gns/bf16.h"
#include "models/gns/mlp.h"

namespace grain {

// Calls fn(row, n, thread) for every tile of kTileRows rows (the last may be shorter).
template <class Fn>
void ForEachTile(Eigen::Index rows, Fn&& fn) {
  const Eigen::Index tiles = (rows + kTileRows - 1) / kTileRows;
  // An explicit team size: with OMP_DYNAMIC the runtime could otherwise pick fewer threads.
#pragma omp parallel for schedule(static) num_threads(omp_get_max_threads())
  for (Eigen::Index t = 0; t < tiles; ++t) {
    fn(t * kTileRows, std::min(kTileRows, rows - t * kTileRows), omp_get_thread_num());
  }
}

// One zeroed copy of `like` per thread that may run a tile.
template <class T>
std::vector<MlpParameters<T>> PartialGradients(const MlpParameters<T>& like) {
  return std::vector<MlpParameters<T>>(static_cast<size_t>(omp_get_max_threads()), like.ZerosLike());
}

// y (=, or += when accumulate) x b: in bf16 through `packed` (b packed) when given, else in T.
template <class T, class X, class B, class Y>
void MultiplyInto(const X& x, const B& b, const bf16::PackedB* packed, Y&& y, bool accumulate) {
  if constexpr (std::is_same_v<T, float>) {
    if (packed != nullptr) {
      bf16::MultiplyPacked(x, *packed, y, accumulate);
      return;
    }
  }
  if (accumulate) {
    y.noalias() += x * b;
  } else {
    y.noalias() = x * b;
  }
}

// g += d^T x (a weight's gradient), in bf16 when `in_bf16`.
template <class T, class D, class X, class G>
void AddWeightGradient(const D& d, const X& x, bool in_bf16, G&& g) {
  if constexpr (std::is_same_v<T, float>) {
    if (in_bf16) {
      bf16::AddTransposedProduct(d, x, g);
      return;
    }
  }
  g.noalias() += d.transpose() * x;
}

// Adds the partials to *grad in thread order.
template <class T>
void SumPartials(const std::vector<MlpParameters<T>>& partials, MlpParameters<T>* grad) {
  for (const auto& partial : partials) grad->Add(partial);
}

}  // namespace grain
