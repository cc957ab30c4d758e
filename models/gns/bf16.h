#pragma once
// bfloat16 matrix products with float32 accumulation (issues 14 and 26; docs/architecture.md,
// "Mixed precision"). The GNS's Linear layers multiply in bf16 and keep everything else
// (bias, ReLU, LayerNorm, residuals, aggregation, loss, Adam, master weights) in float32.
//
// A product C[m, n] += A[m, k] B[k, n] reads A as rows of bf16 and B in pairs of rows
// interleaved ("VNNI": B[2p + s][j] at pair row p, column 2 j + s). The operands are packed
// once into these layouts, padded with zeros (k to 32, m and n to 16), so a kernel only ever
// sees whole blocks; the float32 result is then added to the destination. Every element is
// rounded to bf16 to nearest, ties to even. Two kernels multiply them, chosen once per
// process at run time (one dispatch point, Multiply):
//   amx          AMX's tiles (tdpbf16ps: 16 x 32 bf16 A tiles, 16 x 16 float32 C tiles),
//                where the CPU has AMX-BF16 and the operating system grants the tile state;
//   avx512_bf16  AVX512-BF16's vdpbf16ps (a pair of A broadcast against 16 pairs of B), on
//                every CPU with AVX512-BF16 (AMD Zen 4 and 5, Intel Cooper Lake and later),
//                which the packing needs in any case.
// Both sum each bf16 pair's two exact products into float32 with round to nearest even and
// denormals flushed.
//
// Available() says whether one of them can run here; nothing here may be called otherwise.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "models/gns/mlp.h"

namespace grain::bf16 {

enum class Kernel { kNone, kAmx, kAvx512Bf16 };

// True where this CPU has AVX512-BF16 and the operating system saves the AVX-512 state (the
// kernel is then AMX's where the CPU has AMX-BF16 and the tile state was granted, asked for
// once per process, else AVX512-BF16's), unless the environment sets GRAIN_DISABLE_BF16=1 (to
// run, or test, the float32 fallback; 0 leaves it to the CPU, another value is a UserError).
// Otherwise false. Unavailable() says why there is no kernel, or why it is not AMX's.
bool Available();
const std::string& Unavailable();
// The kernel Multiply uses ("amx", "avx512_bf16" or "none" by KernelName).
Kernel KernelInUse();
std::string KernelName(Kernel kernel);
// Throws UserError naming GRAIN_DISABLE_BF16 when it is set to anything but "", 0 or 1 (the
// command line checks it at start, whether or not bf16 is asked for).
void RequireValidSetting();
// Whether the CPU itself has AVX512-BF16, and AMX-BF16 with it (CPUID alone): where it has,
// the tests require the kernel rather than skip, so a refused state or a broken probe fails
// them.
bool CpuHasBf16Units();
bool CpuHasAmx();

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

// c (=, or += when accumulate) A B, c being [a.m, b.n], by KernelInUse(). Requires a.k == b.k.
void Multiply(const PackedA& a, const PackedB& b, RowsRef<float> c, bool accumulate);
// The same by `kernel` (for the tests and benchmarks that compare the two): AVX512-BF16's
// wherever Available(), AMX's only where KernelInUse() is.
void MultiplyWith(Kernel kernel, const PackedA& a, const PackedB& b, RowsRef<float> c, bool accumulate);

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
