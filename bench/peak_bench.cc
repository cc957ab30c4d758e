// The cores' arithmetic peaks, as the GNS's matrix products would see them (issue 14): a loop
// of independent 512-bit fused multiply-adds in float32 (vfmadd231ps: 16 lanes x 2 flops),
// and of bfloat16 dot products into float32 (vdpbf16ps: 16 lanes x 2 products x 2 flops),
// on 12 accumulators held in registers, more than either instruction's latency times its
// throughput; and AMX's tdpbf16ps on 4 tile accumulators. GFLOP/s in the counters. Skipped
// with the reason on a CPU without the instructions.
#include <immintrin.h>

#include <cstdint>
#include <string>

#include <benchmark/benchmark.h>

#include "models/gns/bf16.h"

namespace {

constexpr int kAccumulators = 12;
constexpr int kRounds = 1000;  // instructions per accumulator per call

// Applies OP to each of the 12 accumulators a0..a11; the empty asm keeps each in a register
// and stops the compiler folding the chains (it emits no instruction).
#define GRAIN_EACH_ACCUMULATOR(OP) OP(a0) OP(a1) OP(a2) OP(a3) OP(a4) OP(a5) OP(a6) OP(a7) OP(a8) OP(a9) OP(a10) OP(a11)
#define GRAIN_INIT(a) __m512 a = _mm512_set1_ps(1e-3f * __LINE__);
#define GRAIN_KEEP(a) asm volatile("" : "+v"(a));
#define GRAIN_SUM(a) sum = _mm512_add_ps(sum, a);

__attribute__((target("avx512f"))) float Lanes(__m512 sum) {
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, sum);
  float total = 0;
  for (float v : lanes) total += v;
  return total;
}

__attribute__((target("avx512f"))) float Fp32FmaLoop(float scale, float shift) {
  GRAIN_EACH_ACCUMULATOR(GRAIN_INIT)
  const __m512 x = _mm512_set1_ps(scale), y = _mm512_set1_ps(shift);
#define GRAIN_FMA(a) a = _mm512_fmadd_ps(a, x, y);
  for (int r = 0; r < kRounds; ++r) {
    GRAIN_EACH_ACCUMULATOR(GRAIN_FMA)
    GRAIN_EACH_ACCUMULATOR(GRAIN_KEEP)
  }
  __m512 sum = _mm512_setzero_ps();
  GRAIN_EACH_ACCUMULATOR(GRAIN_SUM)
  return Lanes(sum);
}

__attribute__((target("avx512f,avx512bf16"))) float Bf16DotLoop(float scale, float shift) {
  GRAIN_EACH_ACCUMULATOR(GRAIN_INIT)
  const __m512bh x = _mm512_cvtne2ps_pbh(_mm512_set1_ps(scale), _mm512_set1_ps(scale));
  const __m512bh y = _mm512_cvtne2ps_pbh(_mm512_set1_ps(shift), _mm512_set1_ps(shift));
#define GRAIN_DOT(a) a = _mm512_dpbf16_ps(a, x, y);
  for (int r = 0; r < kRounds; ++r) {
    GRAIN_EACH_ACCUMULATOR(GRAIN_DOT)
    GRAIN_EACH_ACCUMULATOR(GRAIN_KEEP)
  }
  __m512 sum = _mm512_setzero_ps();
  GRAIN_EACH_ACCUMULATOR(GRAIN_SUM)
  return Lanes(sum);
}

// Times `loop` (flops_per_call each call) where the CPU has `feature` (`supported`:
// __builtin_cpu_supports of it, which takes only a literal).
void Peak(benchmark::State& state, bool supported, const char* feature, float (*loop)(float, float),
          double flops_per_call, float scale, float shift) {
  if (!supported) {
    state.SkipWithError((std::string("this CPU has no ") + feature).c_str());
    return;
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(scale);
    benchmark::DoNotOptimize(loop(scale, shift));
  }
  state.counters["GFLOP/s"] = benchmark::Counter(flops_per_call * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_PeakFp32Fma(benchmark::State& state) {
  // 16 lanes x (multiply + add)
  Peak(state, __builtin_cpu_supports("avx512f"), "avx512f", Fp32FmaLoop, 32.0 * kAccumulators * kRounds, 0.999f, 1e-6f);
}

void BM_PeakBf16Dot(benchmark::State& state) {
  // 16 lanes x 2 products x (multiply + add)
  Peak(state, __builtin_cpu_supports("avx512bf16"), "avx512bf16", Bf16DotLoop, 64.0 * kAccumulators * kRounds, 0.5f,
       1e-3f);
}

// AMX: tdpbf16ps into 4 independent 16 x 16 float32 tiles from 2 A and 2 B tiles held in the
// tile registers (no loads): 16 x 16 x 32 products x 2 flops each. bf16::Available() asks
// for the tile state first.
__attribute__((target("amx-tile,amx-bf16"))) float AmxLoop(float, float) {
  struct alignas(64) {
    uint8_t palette = 1, start = 0, reserved[14] = {};
    uint16_t bytes[16] = {64, 64, 64, 64, 64, 64, 64, 64};
    uint8_t rows[16] = {16, 16, 16, 16, 16, 16, 16, 16};
  } config;
  _tile_loadconfig(&config);
  alignas(64) static uint16_t ones[16 * 32];
  for (uint16_t& v : ones) v = 0x3c00;  // 2^-7 in bf16: sums stay small
  alignas(64) float out[16 * 16];
  _tile_loadd(4, ones, 64);
  _tile_loadd(5, ones, 64);
  _tile_loadd(6, ones, 64);
  _tile_loadd(7, ones, 64);
  _tile_zero(0);
  _tile_zero(1);
  _tile_zero(2);
  _tile_zero(3);
  for (int r = 0; r < kRounds; ++r) {
    _tile_dpbf16ps(0, 4, 6);
    _tile_dpbf16ps(1, 4, 7);
    _tile_dpbf16ps(2, 5, 6);
    _tile_dpbf16ps(3, 5, 7);
  }
  _tile_stored(0, out, 64);
  return out[0];
}

void BM_PeakAmxBf16(benchmark::State& state) {
  Peak(state, grain::bf16::Available(), "AMX-BF16 granted to this process", AmxLoop, 4.0 * 16 * 16 * 32 * 2 * kRounds,
       0, 0);
}

BENCHMARK(BM_PeakFp32Fma);
BENCHMARK(BM_PeakBf16Dot);
BENCHMARK(BM_PeakAmxBf16);

}  // namespace
