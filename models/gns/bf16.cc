#include "models/gns/bf16.h"

#include <cpuid.h>
#include <immintrin.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <sys/syscall.h>

#include "common/error.h"

// Every function that uses AMX or AVX-512 carries its target, so that the file builds for any
// x86-64 and Available() can run on a CPU without them.
#define GRAIN_AMX __attribute__((target("amx-tile,amx-bf16,avx512f,avx512bw,avx512vl,avx512bf16")))
#define GRAIN_AVX512 __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))

namespace grain::bf16 {
namespace {

using Index = Eigen::Index;

constexpr Index kTileRows = 16;  // rows of every tile; float32 columns of a C tile
constexpr Index kStep = 32;      // bf16 per A tile row: the k of one tdpbf16ps

Index RoundUp(Index v, Index multiple) { return (v + multiple - 1) / multiple * multiple; }

// Linux's arch_prctl request for the AMX tile data state (asm/prctl.h, XFEATURE_XTILEDATA).
constexpr int kArchRequestPermission = 0x1023;
constexpr int kTileDataFeature = 18;

struct Support {
  Kernel kernel = Kernel::kNone;
  std::string why;  // why none, or why not AMX
};

// The CPU's bf16 units in CPUID, asked once (CPUID is slow, and in a virtual machine it traps
// to the hypervisor: asked per product it took two thirds of a bf16 forward pass).
struct Units {
  bool amx = false, avx512_bf16 = false;
};
Units AskCpuUnits() {
  Units units;
  unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (!__get_cpuid_count(7, 0, &eax, &ebx, &ecx, &edx)) return units;
  constexpr unsigned kAmxBf16 = 1u << 22, kAmxTile = 1u << 24;  // CPUID.(7, 0):EDX (not in every cpuid.h)
  units.amx = (edx & kAmxTile) && (edx & kAmxBf16);
  unsigned eax1 = 0, ebx1 = 0, ecx1 = 0, edx1 = 0;
  __get_cpuid_count(7, 1, &eax1, &ebx1, &ecx1, &edx1);
  units.avx512_bf16 = (eax1 & (1u << 5)) != 0;  // CPUID.(7, 1):EAX bit 5
  return units;
}
const Units& CpuUnits() {
  static const Units units = AskCpuUnits();
  return units;
}

}  // namespace

void RequireValidSetting() {
  const char* off = std::getenv("GRAIN_DISABLE_BF16");
  if (off == nullptr || *off == '\0' || std::string(off) == "0" || std::string(off) == "1") return;
  throw UserError(std::string("GRAIN_DISABLE_BF16=") + off +
                  ": give 1 (bf16 products in fp32) or 0 (as the CPU allows)");
}

namespace {

// The kernel this process uses: AMX where the CPU has it and the kernel grants the tile state,
// else AVX512-BF16 (vdpbf16ps; also what packs the operands, so AMX needs it too), else none.
Support Probe() {
  RequireValidSetting();
  if (const char* off = std::getenv("GRAIN_DISABLE_BF16"); off != nullptr && std::string(off) == "1") {
    return {Kernel::kNone, "GRAIN_DISABLE_BF16 is set"};
  }
  const Units& units = CpuUnits();
  if (!units.avx512_bf16) {
    return {Kernel::kNone, units.amx ? "this CPU has AMX-BF16 but no AVX512-BF16, which packs the operands"
                                     : "this CPU has neither AVX512-BF16 nor AMX-BF16"};
  }
  unsigned eax1 = 0, ebx1 = 0, ecx1 = 0, edx1 = 0;
  // The operating system saves the AVX-512 state (XCR0 bits 5-7; xgetbv needs OSXSAVE).
  __get_cpuid(1, &eax1, &ebx1, &ecx1, &edx1);
  if (!(ecx1 & bit_OSXSAVE)) return {Kernel::kNone, "the operating system does not enable XSAVE"};
  unsigned xcr0_low = 0, xcr0_high = 0;
  __asm__("xgetbv" : "=a"(xcr0_low), "=d"(xcr0_high) : "c"(0));
  if ((xcr0_low & 0xe6) != 0xe6) return {Kernel::kNone, "the operating system does not enable the AVX-512 state"};
  if (!units.amx) return {Kernel::kAvx512Bf16, "this CPU has no AMX-BF16"};
  if (syscall(SYS_arch_prctl, kArchRequestPermission, kTileDataFeature) != 0) {
    return {Kernel::kAvx512Bf16, "the kernel does not grant the AMX tile state (arch_prctl)"};
  }
  return {Kernel::kAmx, ""};
}

const Support& Supported() {
  static const Support support = Probe();
  return support;
}

// ldtilecfg's 64 bytes: palette 1, every tile 16 rows of 64 bytes.
struct alignas(64) TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t bytes_per_row[16] = {};
  uint8_t rows[16] = {};
};

uint16_t RoundBits(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  if ((bits & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((bits >> 16) | 0x40);  // quiet NaN
  bits += 0x7fffu + ((bits >> 16) & 1u);
  return static_cast<uint16_t>(bits >> 16);
}

// Sizes a buffer, keeping its storage (and stale values: each packing writes or zeroes every
// element).
void Resize(std::vector<uint16_t>* data, Index size) { data->resize(static_cast<size_t>(size)); }
void Zero(uint16_t* from, Index count) {
  if (count > 0) std::memset(from, 0, static_cast<size_t>(count) * sizeof(uint16_t));
}

// The AMX kernel: c [m_pad, n_pad] float32 (row stride ldc floats) = A B, or += A B when
// `load_c`, over whole tiles, in blocks of 2 x 2 C tiles (tiles 0-3) from 2 A tiles (4, 5)
// and 2 B tiles (6, 7).
GRAIN_AMX void AmxKernel(const PackedA& a, const PackedB& b, float* c, Index ldc, bool load_c) {
  // Loaded on every call: another library on this thread may have configured the tiles.
  TileConfig config;
  for (int t = 0; t < 8; ++t) {
    config.rows[t] = kTileRows;
    config.bytes_per_row[t] = 64;
  }
  _tile_loadconfig(&config);
  const Index m_tiles = a.m_pad / kTileRows, n_tiles = b.n_pad / kTileRows, steps = a.k_pad / kStep;
  const Index lda = a.k_pad * 2, ldb = b.n_pad * 4, ldc_bytes = ldc * 4;  // bytes
  const char* a_base = reinterpret_cast<const char*>(a.data.data());
  const char* b_base = reinterpret_cast<const char*>(b.data.data());
  for (Index mi = 0; mi < m_tiles; mi += 2) {
    const bool two_m = mi + 1 < m_tiles;
    for (Index ni = 0; ni < n_tiles; ni += 2) {
      const bool two_n = ni + 1 < n_tiles;
      char* c_tile = reinterpret_cast<char*>(c) + mi * kTileRows * ldc_bytes + ni * kTileRows * 4;
      if (load_c) {
        _tile_loadd(0, c_tile, ldc_bytes);
        if (two_n) _tile_loadd(1, c_tile + kTileRows * 4, ldc_bytes);
        if (two_m) _tile_loadd(2, c_tile + kTileRows * ldc_bytes, ldc_bytes);
        if (two_m && two_n) _tile_loadd(3, c_tile + kTileRows * ldc_bytes + kTileRows * 4, ldc_bytes);
      } else {
        _tile_zero(0);
        _tile_zero(1);
        _tile_zero(2);
        _tile_zero(3);
      }
      for (Index s = 0; s < steps; ++s) {
        const char* a_tile = a_base + mi * kTileRows * lda + s * kStep * 2;
        const char* b_tile = b_base + s * kTileRows * ldb + ni * kTileRows * 4;
        _tile_loadd(4, a_tile, lda);
        _tile_loadd(6, b_tile, ldb);
        _tile_dpbf16ps(0, 4, 6);
        if (two_n) {
          _tile_loadd(7, b_tile + kTileRows * 4, ldb);
          _tile_dpbf16ps(1, 4, 7);
        }
        if (two_m) {
          _tile_loadd(5, a_tile + kTileRows * lda, lda);
          _tile_dpbf16ps(2, 5, 6);
          if (two_n) _tile_dpbf16ps(3, 5, 7);
        }
      }
      _tile_stored(0, c_tile, ldc_bytes);
      if (two_n) _tile_stored(1, c_tile + kTileRows * 4, ldc_bytes);
      if (two_m) _tile_stored(2, c_tile + kTileRows * ldc_bytes, ldc_bytes);
      if (two_m && two_n) _tile_stored(3, c_tile + kTileRows * ldc_bytes + kTileRows * 4, ldc_bytes);
    }
  }
}

// The AVX512-BF16 kernel over the same packed operands: c [m_pad, n_pad] float32 (row stride
// ldc floats) = A B, or += A B when `load_c`. Each bf16 pair (a[i][2p], a[i][2p + 1]) is
// broadcast against B's pair row p, 16 pairs a vector, and vdpbf16ps adds the pair's two
// products to the float32 sums (round to nearest even, denormals flushed, as AMX). Blocks of
// kRows rows x kBlocks vectors of 16 columns: kRows x kBlocks accumulators in registers.
template <int kRows, int kBlocks>
GRAIN_AVX512 void KernelBlock(const uint32_t* a_pairs, Index pairs, const uint16_t* b, Index n_pad, float* c, Index ldc,
                              bool load_c) {
  __m512 acc[kRows][kBlocks];
  for (int r = 0; r < kRows; ++r) {
    for (int q = 0; q < kBlocks; ++q) acc[r][q] = load_c ? _mm512_loadu_ps(c + r * ldc + 16 * q) : _mm512_setzero_ps();
  }
  for (Index p = 0; p < pairs; ++p) {
    __m512bh bv[kBlocks];
    for (int q = 0; q < kBlocks; ++q) {
      bv[q] = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + p * 2 * n_pad + 32 * q));
    }
    for (int r = 0; r < kRows; ++r) {
      const __m512bh av = reinterpret_cast<__m512bh>(_mm512_set1_epi32(static_cast<int>(a_pairs[r * pairs + p])));
      for (int q = 0; q < kBlocks; ++q) acc[r][q] = _mm512_dpbf16_ps(acc[r][q], av, bv[q]);
    }
  }
  for (int r = 0; r < kRows; ++r) {
    for (int q = 0; q < kBlocks; ++q) _mm512_storeu_ps(c + r * ldc + 16 * q, acc[r][q]);
  }
}

// Rows [0, m_pad) of columns [j0, j0 + 16 kBlocks), kRows rows at a time.
template <int kRows, int kBlocks>
GRAIN_AVX512 void KernelColumns(const PackedA& a, const PackedB& b, Index j0, float* c, Index ldc, bool load_c) {
  const Index pairs = a.k_pad / 2;
  const auto* a_pairs = reinterpret_cast<const uint32_t*>(a.data.data());
  for (Index i0 = 0; i0 < a.m_pad; i0 += kRows) {
    KernelBlock<kRows, kBlocks>(a_pairs + i0 * pairs, pairs, b.data.data() + 2 * j0, b.n_pad, c + i0 * ldc + j0, ldc,
                                load_c);
  }
}

// Blocks of 16 accumulators whatever the width: 4 rows x 4 vectors of columns, and for the
// last 1 to 3 vectors (n_pad is a multiple of 16) more rows at once, so that the sums are
// never one long chain of dependent vdpbf16ps (m_pad is a multiple of 16).
GRAIN_AVX512 void KernelAvx512(const PackedA& a, const PackedB& b, float* c, Index ldc, bool load_c) {
  Index j0 = 0;
  for (; j0 + 64 <= b.n_pad; j0 += 64) KernelColumns<4, 4>(a, b, j0, c, ldc, load_c);
  const Index left = (b.n_pad - j0) / 16;
  if (left == 3) KernelColumns<4, 3>(a, b, j0, c, ldc, load_c);
  if (left == 2) KernelColumns<8, 2>(a, b, j0, c, ldc, load_c);
  if (left == 1) KernelColumns<16, 1>(a, b, j0, c, ldc, load_c);
}

// Converts n <= 16 floats to bf16 at dst (the rest of dst untouched).
GRAIN_AVX512 void ConvertRow16(const float* src, Index n, uint16_t* dst) {
  const __mmask16 mask = n >= 16 ? __mmask16(0xffff) : __mmask16((1u << n) - 1);
  const __m512 v = _mm512_maskz_loadu_ps(mask, src);
  _mm256_mask_storeu_epi16(dst, mask, reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(v)));
}

// Transposes the 16 x 16 floats in r (row i = r[i]).
GRAIN_AVX512 void Transpose16(__m512 r[16]) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {
    r[i] = _mm512_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(1, 0, 1, 0));
    r[i + 1] = _mm512_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(3, 2, 3, 2));
    r[i + 2] = _mm512_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(1, 0, 1, 0));
    r[i + 3] = _mm512_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int i = 0; i < 4; ++i) {
    t[i] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0x88);
    t[i + 4] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0xdd);
    t[i + 8] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0x88);
    t[i + 12] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0xdd);
  }
  for (int i = 0; i < 8; ++i) {
    r[i] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0x88);
    r[i + 8] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0xdd);
  }
}

// Sizes *out for an [m, k] operand, padded; zeroes the rows past m (the packings write or
// zero the rest).
void ShapeA(Index m, Index k, PackedA* out) {
  out->m = m;
  out->k = k;
  out->m_pad = RoundUp(std::max<Index>(m, 1), kTileRows);
  out->k_pad = RoundUp(std::max<Index>(k, 1), kStep);
  Resize(&out->data, out->m_pad * out->k_pad);
  Zero(out->data.data() + m * out->k_pad, (out->m_pad - m) * out->k_pad);
}

GRAIN_AVX512 void PackAImpl(ConstRowsRef<float> src, PackedA* out) {
  ShapeA(src.rows(), src.cols(), out);
  for (Index i = 0; i < out->m; ++i) {
    const float* row = src.data() + i * src.outerStride();
    uint16_t* dst = out->data.data() + i * out->k_pad;
    for (Index j = 0; j < out->k; j += 16) ConvertRow16(row + j, std::min<Index>(16, out->k - j), dst + j);
    Zero(dst + out->k, out->k_pad - out->k);
  }
}

// A = src^T, src [k, m]: 16 x 16 blocks of src transposed in registers, then converted.
GRAIN_AVX512 void PackATransposedImpl(ConstRowsRef<float> src, PackedA* out) {
  ShapeA(src.cols(), src.rows(), out);
  const Index written = RoundUp(out->k, 16);  // columns the blocks below write (zeros past k)
  for (Index i = 0; i < out->m; ++i) Zero(out->data.data() + i * out->k_pad + written, out->k_pad - written);
  for (Index m0 = 0; m0 < out->m; m0 += 16) {
    const Index width = std::min<Index>(16, out->m - m0);
    const __mmask16 mask = width >= 16 ? __mmask16(0xffff) : __mmask16((1u << width) - 1);
    for (Index k0 = 0; k0 < out->k; k0 += 16) {
      const Index height = std::min<Index>(16, out->k - k0);
      __m512 r[16];
      for (Index i = 0; i < 16; ++i) {
        r[i] = i < height ? _mm512_maskz_loadu_ps(mask, src.data() + (k0 + i) * src.outerStride() + m0)
                          : _mm512_setzero_ps();
      }
      Transpose16(r);
      for (Index i = 0; i < width; ++i) {
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out->data.data() + (m0 + i) * out->k_pad + k0),
                            reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(r[i])));
      }
    }
  }
}

// B = src [k, n]: rows 2p and 2p + 1 converted together and interleaved.
GRAIN_AVX512 void PackBImpl(ConstRowsRef<float> src, PackedB* out) {
  out->k = src.rows();
  out->n = src.cols();
  out->k_pad = RoundUp(std::max<Index>(out->k, 1), kStep);
  out->n_pad = RoundUp(std::max<Index>(out->n, 1), kTileRows);
  Resize(&out->data, out->k_pad * out->n_pad);
  const Index pairs = (out->k + 1) / 2;
  for (Index p = 0; p < pairs; ++p) Zero(out->data.data() + p * 2 * out->n_pad + 2 * out->n, 2 * (out->n_pad - out->n));
  Zero(out->data.data() + pairs * 2 * out->n_pad, (out->k_pad / 2 - pairs) * 2 * out->n_pad);
  // Element 2 j + s of the result takes lane j of row s: low half row 2p, high half row 2p + 1.
  alignas(64) uint16_t order[32];
  for (int j = 0; j < 16; ++j) {
    order[2 * j] = static_cast<uint16_t>(j);
    order[2 * j + 1] = static_cast<uint16_t>(16 + j);
  }
  const __m512i interleave = _mm512_load_si512(order);
  for (Index p = 0; 2 * p < out->k; ++p) {
    const float* row0 = src.data() + 2 * p * src.outerStride();
    const float* row1 = row0 + src.outerStride();
    const bool second = 2 * p + 1 < out->k;
    uint16_t* dst = out->data.data() + p * 2 * out->n_pad;
    for (Index j = 0; j < out->n; j += 16) {
      const Index width = std::min<Index>(16, out->n - j);
      const __mmask16 mask = width >= 16 ? __mmask16(0xffff) : __mmask16((1u << width) - 1);
      const __m512 low = _mm512_maskz_loadu_ps(mask, row0 + j);
      const __m512 high = second ? _mm512_maskz_loadu_ps(mask, row1 + j) : _mm512_setzero_ps();
      const __m512i both = reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(high, low));
      const __mmask32 mask2 = width >= 16 ? __mmask32(0xffffffffu) : __mmask32((1ull << (2 * width)) - 1);
      _mm512_mask_storeu_epi16(dst + 2 * j, mask2, _mm512_permutexvar_epi16(interleave, both));
    }
  }
}

// Per-thread buffers of the products' activations and float32 tiles.
struct Scratch {
  PackedA a;
  PackedB b;
  std::vector<float> c;
};
Scratch& ThreadScratch() {
  static thread_local Scratch scratch;
  return scratch;
}

}  // namespace

bool Available() { return Supported().kernel != Kernel::kNone; }
bool CpuHasBf16Units() { return CpuUnits().avx512_bf16; }
bool CpuHasAmx() { return CpuUnits().amx && CpuUnits().avx512_bf16; }
const std::string& Unavailable() { return Supported().why; }
Kernel KernelInUse() { return Supported().kernel; }
std::string KernelName(Kernel kernel) {
  switch (kernel) {
    case Kernel::kAmx:
      return "amx";
    case Kernel::kAvx512Bf16:
      return "avx512_bf16";
    case Kernel::kNone:
      break;
  }
  return "none";
}

float Round(float x) {
  const uint32_t bits = static_cast<uint32_t>(RoundBits(x)) << 16;
  float y;
  std::memcpy(&y, &bits, sizeof y);
  return y;
}

void PackA(ConstRowsRef<float> src, PackedA* out) { PackAImpl(src, out); }
void PackATransposed(ConstRowsRef<float> src, PackedA* out) { PackATransposedImpl(src, out); }
void PackB(ConstRowsRef<float> src, PackedB* out) { PackBImpl(src, out); }

// B = src^T, src [n, k]: pair row p holds (src[j][2p], src[j][2p + 1]) for each j. Weights only
// (packed once per optimiser step), so plain loops.
void PackBTransposed(ConstRowsRef<float> src, PackedB* out) {
  out->k = src.cols();
  out->n = src.rows();
  out->k_pad = RoundUp(std::max<Index>(out->k, 1), kStep);
  out->n_pad = RoundUp(std::max<Index>(out->n, 1), kTileRows);
  out->data.assign(static_cast<size_t>(out->k_pad * out->n_pad), 0);
  for (Index j = 0; j < out->n; ++j) {
    for (Index k = 0; k < out->k; ++k) out->data[(k / 2) * 2 * out->n_pad + 2 * j + (k % 2)] = RoundBits(src(j, k));
  }
}

void Multiply(const PackedA& a, const PackedB& b, RowsRef<float> c, bool accumulate) {
  // The one dispatch point: the kernel Probe chose, once per process (it also asks the
  // operating system for the tile state).
  MultiplyWith(KernelInUse(), a, b, c, accumulate);
}

void MultiplyWith(Kernel kernel, const PackedA& a, const PackedB& b, RowsRef<float> c, bool accumulate) {
  GRAIN_CHECK(a.k == b.k && a.k_pad == b.k_pad && c.rows() == a.m && c.cols() == b.n);
  GRAIN_CHECK(kernel != Kernel::kNone && (kernel != Kernel::kAmx || KernelInUse() == Kernel::kAmx) &&
              CpuHasBf16Units());
  const auto run = [kernel, &a, &b](float* out, Index ldc, bool load_c) {
    if (kernel == Kernel::kAmx) {
      AmxKernel(a, b, out, ldc, load_c);
    } else {
      KernelAvx512(a, b, out, ldc, load_c);
    }
  };
  if (a.m == a.m_pad && b.n == b.n_pad && c.innerStride() == 1) {
    // Whole tiles: straight into c (and from it, accumulating).
    run(c.data(), c.outerStride(), accumulate);
    return;
  }
  std::vector<float>& tiles = ThreadScratch().c;
  tiles.resize(static_cast<size_t>(a.m_pad * b.n_pad));
  run(tiles.data(), b.n_pad, false);
  const Eigen::Map<const MatrixRows<float>, 0, Eigen::OuterStride<>> product(tiles.data(), a.m, b.n,
                                                                             Eigen::OuterStride<>(b.n_pad));
  if (accumulate) {
    c += product;
  } else {
    c = product;
  }
}

void MultiplyPacked(ConstRowsRef<float> x, const PackedB& b, RowsRef<float> y, bool accumulate) {
  Scratch& scratch = ThreadScratch();
  PackA(x, &scratch.a);
  Multiply(scratch.a, b, y, accumulate);
}

MlpPack PackMlp(const MlpParameters<float>& mlp, int first_blocks, bool backward) {
  GRAIN_CHECK(Available());
  MlpPack pack;
  pack.forward.resize(mlp.weight.size());
  if (backward) pack.backward.resize(mlp.weight.size());
  for (size_t layer = 0; layer < mlp.weight.size(); ++layer) {
    const MatrixRows<float>& w = mlp.weight[layer];
    const int blocks = layer == 0 ? first_blocks : 1;
    GRAIN_CHECK(w.cols() % blocks == 0);
    const Index width = w.cols() / blocks;
    pack.forward[layer].resize(blocks);
    if (backward) pack.backward[layer].resize(blocks);
    for (int block = 0; block < blocks; ++block) {
      PackBTransposed(w.middleCols(block * width, width), &pack.forward[layer][block]);
      if (backward) PackB(w.middleCols(block * width, width), &pack.backward[layer][block]);
    }
  }
  return pack;
}

void AddTransposedProduct(ConstRowsRef<float> d, ConstRowsRef<float> x, RowsRef<float> g) {
  Scratch& scratch = ThreadScratch();
  PackATransposed(d, &scratch.a);
  PackB(x, &scratch.b);
  Multiply(scratch.a, scratch.b, g, true);
}

}  // namespace grain::bf16
