#pragma once
// bfloat16 matrix products with float32 accumulation on the CPU's AMX tiles (issue 14;
// docs/architecture.md, "Mixed precision"). The GNS's Linear layers multiply in bf16 and keep
// everything else (bias, ReLU, LayerNorm, residuals, aggregation, loss, Adam, master weights)
// in float32.
//
// An AMX product C[m, n] += A[m, k] B[k, n] (tdpbf16ps) reads A as rows of bf16 and B in pairs
// of rows interleaved ("VNNI": B[2p + s][j] at pair row p, column 2 j + s), 16 x 32 bf16 per
// tile, and accumulates 16 x 16 float32 tiles. The operands are packed once into these
// layouts, padded with zeros (k to 32, m and n to 16), so the kernel only ever sees whole
// tiles; the float32 tiles are then added to the destination. Every element is rounded to
// bf16 to nearest, ties to even.
//
// Available() says whether the CPU has AMX-BF16 and the kernel lets this process use it;
// nothing here may be called otherwise.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "models/gns/mlp.h"

namespace grain::bf16 {

// True where this CPU has AMX-BF16 and AVX512-BF16 and the kernel granted the tile state
// (asked for once per process), unless the environment sets GRAIN_DISABLE_BF16=1 (to run, or
// test, the float32 fallback; 0 leaves it to the CPU, another value is a UserError). Otherwise false, and Unavailable()
// says why.
bool Available();
const std::string& Unavailable();
// Throws UserError naming GRAIN_DISABLE_BF16 when it is set to anything but "", 0 or 1 (the
// command line checks it at start, whether or not bf16 is asked for).
void RequireValidSetting();
// Whether the CPU itself has AMX-BF16 and AVX512-BF16 (CPUID alone): where it has, the tests
// require Available() rather than skip, so a refused tile state or a broken probe fails them.
bool CpuHasBf16Units();

// The B operand [k, n]: pair rows of 2 x n_pad bf16, k padded to k_pad (a multiple of 32).
struct PackedB {
  std::vector<uint16_t> data;
  Eigen::Index k = 0, n = 0, k_pad = 0, n_pad = 0;
};
// The A operand [m, k]: rows of k_pad bf16, m padded to m_pad (a multiple of 16).
struct PackedA {
  std::vector<uint16_t> data;
  Eigen::Index m = 0, k = 0, m_pad = 0, k_pad = 0;
};

void PackB(ConstRowsRef<float> src, PackedB* out);            // B = src
void PackBTransposed(ConstRowsRef<float> src, PackedB* out);  // B = src^T
void PackA(ConstRowsRef<float> src, PackedA* out);            // A = src
void PackATransposed(ConstRowsRef<float> src, PackedA* out);  // A = src^T

// c (=, or += when accumulate) A B, c being [a.m, b.n]. Requires a.k == b.k.
void Multiply(const PackedA& a, const PackedB& b, RowsRef<float> c, bool accumulate);

// The GNS's products, packing their activations in per-thread buffers:
// y (=, or += when accumulate) x B, B packed (a layer's w^T forward, its w backward);
void MultiplyPacked(ConstRowsRef<float> x, const PackedB& b, RowsRef<float> y, bool accumulate);
// g += d^T x (a weight's gradient: d [rows, out], x [rows, in]).
void AddTransposedProduct(ConstRowsRef<float> d, ConstRowsRef<float> x, RowsRef<float> g);

// An MLP's weights packed for its products: per layer and column block of the weight, w^T
// (forward: x w^T) and, for training, w (backward: d w). The first layer's weight is split
// into `first_blocks` column blocks of equal width, as the network multiplies them
// (network.h); the later layers are one block.
struct MlpPack {
  std::vector<std::vector<PackedB>> forward, backward;  // [layer][block]
};
MlpPack PackMlp(const MlpParameters<float>& mlp, int first_blocks, bool backward);

// x rounded to bf16 (to nearest, ties to even) and back: the value the kernel multiplies.
float Round(float x);

}  // namespace grain::bf16
