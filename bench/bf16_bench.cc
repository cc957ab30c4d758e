// One tile's Linear product in the three ways issue 14 weighs (bench/README.md, "bfloat16
// products"): y = x w^T for a tile of 128 rows, x [128, K] float32, w [N, K], single thread.
//   BM_TileProduct/K/N/0: Eigen in float32 (grain's fp32 path);
//   BM_TileProduct/K/N/1: grain's bf16 kernel (bf16.h: AMX's, else AVX512-BF16's, the label), x packed to
//     bf16 in the loop, w^T packed once;
//   BM_TileProduct/K/N/2: oneDNN's matmul (Debian libdnnl-dev; built in where CMake finds it),
//     x reordered to bf16 in the loop, w^T in the layout oneDNN picks, reordered once; the
//     implementation it chose is the label (brg:avx512_core_amx_bf16 on an AMX CPU).
// BM_TileWeightGradient/K/N/{0,1}: g += d^T x over the tile (d [128, N], x [128, K]), Eigen
// float32 and grain's kernel (both operands packed in the loop).
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "common/parallel.h"
#include "models/gns/bf16.h"
#ifdef GRAIN_HAS_DNNL
#include <dnnl.hpp>
#endif

namespace grain {
namespace {

constexpr Eigen::Index kRows = 128;

MatrixRows<float> Random(Eigen::Index rows, Eigen::Index cols, uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::normal_distribution<float> normal;
  MatrixRows<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(generator);
  return m;
}

void Flops(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

#ifdef GRAIN_HAS_DNNL
void OneDnnProduct(benchmark::State& state, const MatrixRows<float>& x, const MatrixRows<float>& w,
                   MatrixRows<float>* y) {
  using dt = dnnl::memory::data_type;
  using tag = dnnl::memory::format_tag;
  const dnnl::memory::dim m = x.rows(), k = x.cols(), n = w.rows();
  dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  dnnl::stream stream(engine);
  const dnnl::memory::desc x32({m, k}, dt::f32, tag::ab), x16({m, k}, dt::bf16, tag::ab);
  const dnnl::memory::desc w32({k, n}, dt::f32, tag::ba), w16({k, n}, dt::bf16, tag::any);
  const dnnl::memory::desc y32({m, n}, dt::f32, tag::ab);
  const dnnl::matmul::primitive_desc product(dnnl::matmul::desc(x16, w16, y32), engine);
  dnnl::memory x32_memory(x32, engine, const_cast<float*>(x.data())), x16_memory(x16, engine);
  dnnl::memory w32_memory(w32, engine, const_cast<float*>(w.data())), w16_memory(product.weights_desc(), engine);
  dnnl::memory y_memory(y32, engine, y->data());
  dnnl::reorder(w32_memory, w16_memory).execute(stream, w32_memory, w16_memory);
  const dnnl::reorder to_bf16(x32_memory, x16_memory);
  const dnnl::matmul matmul(product);
  state.SetLabel(product.impl_info_str());
  for (auto _ : state) {
    to_bf16.execute(stream, x32_memory, x16_memory);
    matmul.execute(stream, {{DNNL_ARG_SRC, x16_memory}, {DNNL_ARG_WEIGHTS, w16_memory}, {DNNL_ARG_DST, y_memory}});
    stream.wait();
    benchmark::DoNotOptimize(y->data());
  }
}
#endif

void BM_TileProduct(benchmark::State& state) {
  SetThreadCount(1);
  const Eigen::Index k = state.range(0), n = state.range(1);
  const MatrixRows<float> x = Random(kRows, k, 1), w = Random(n, k, 2);
  MatrixRows<float> y(kRows, n);
  if (state.range(2) == 0) {
    for (auto _ : state) {
      y.noalias() = x * w.transpose();
      benchmark::DoNotOptimize(y.data());
    }
  } else if (state.range(2) == 1) {
    if (!bf16::Available()) return state.SkipWithError(bf16::Unavailable().c_str());
    state.SetLabel(bf16::KernelName(bf16::KernelInUse()));
    bf16::PackedB w_t;
    bf16::PackBTransposed(w, &w_t);
    for (auto _ : state) {
      bf16::MultiplyPacked(x, w_t, y, false);
      benchmark::DoNotOptimize(y.data());
    }
  } else {
#ifdef GRAIN_HAS_DNNL
    OneDnnProduct(state, x, w, &y);
#else
    return state.SkipWithError("built without oneDNN (scripts/setup.sh --peers installs libdnnl-dev)");
#endif
  }
  Flops(state, 2.0 * kRows * k * n);
}

void BM_TileWeightGradient(benchmark::State& state) {
  const Eigen::Index k = state.range(0), n = state.range(1);
  const MatrixRows<float> d = Random(kRows, n, 3), x = Random(kRows, k, 4);
  MatrixRows<float> g = MatrixRows<float>::Zero(n, k);
  if (state.range(2) == 1 && !bf16::Available()) return state.SkipWithError(bf16::Unavailable().c_str());
  for (auto _ : state) {
    if (state.range(2) == 0) {
      g.noalias() += d.transpose() * x;
    } else {
      bf16::AddTransposedProduct(d, x, g);
    }
    benchmark::DoNotOptimize(g.data());
  }
  Flops(state, 2.0 * kRows * k * n);
}

// Args: K, N, implementation. The network's shapes: latent 32, 64 and 128, and the edge
// update's first layer as one product (K = 3 x 128).
void TileShapes(benchmark::internal::Benchmark* b) {
  for (auto [k, n] : {std::pair<int, int>{32, 32}, {64, 64}, {128, 128}, {384, 128}}) {
    for (int implementation : {0, 1, 2}) b->Args({k, n, implementation});
  }
  b->Unit(benchmark::kMicrosecond)->UseRealTime();
}
void GradientShapes(benchmark::internal::Benchmark* b) {
  for (int width : {32, 64, 128}) {
    for (int implementation : {0, 1}) b->Args({width, width, implementation});
  }
  b->Unit(benchmark::kMicrosecond)->UseRealTime();
}

}  // namespace

BENCHMARK(BM_TileProduct)->Apply(TileShapes);
BENCHMARK(BM_TileWeightGradient)->Apply(GradientShapes);

}  // namespace grain
