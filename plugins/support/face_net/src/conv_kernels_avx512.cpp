// The AVX-512 matrix product for the 1x1 convolutions (conv_kernels.hpp says why it lives in
// its own file). The same rules as conv_kernels_avx2.cpp: every function that uses AVX-512
// carries VITA_AVX512 and has internal linkage or is an entry point of conv_kernels.hpp; no
// Eigen, no standard-library templates, no lambdas.
//
// Why a third kernel set: on CPUs whose AVX-512 units are full width (this machine's EPYC),
// the 1x1 convolutions of the SSD run at about 1.6 times the AVX2 speed (vita_bench --only
// kernels). The depthwise convolution stays on the AVX2 kernel: it is bound by memory, not by
// the width of the FMAs.
#include "vita_face_net/conv_kernels.hpp"

#include <immintrin.h>
#include <cstdint>
#include <cstring>

#define VITA_AVX512 __attribute__((target("avx512f,avx2,fma")))

namespace vita::face_net::kernels::avx512 {

namespace {

// A micro-kernel computes kRows x kCols outputs in 24 of the 32 zmm registers (12 rows x 2
// vectors of 16): 24 FMAs per step of k for 2 loads and 12 broadcasts. kDepth steps of k keep
// one packed panel of b (kDepth x kCols floats, 32 KB) in L1/L2 while it is swept over
// kBlockRows rows of a.
constexpr int kRows = 12;
constexpr int kCols = 32;
constexpr int kDepth = 256;
constexpr int kBlockRows = 96;  // a multiple of kRows

int min_int(int x, int y) { return x < y ? x : y; }

// Rows x kCols outputs at c: c = a * panel (+ bias when `bias` is given, the first block of k;
// else added to what c holds). Only the first `width` columns are read and written.
template <int Rows>
VITA_AVX512 void micro_kernel(int depth, const float* a, int lda, const float* panel, const float* bias, float* c,
                              int ldc, int width) {
  // The loops over the rows are unrolled by force: at -O2 GCC would keep acc in memory.
  __m512 acc[Rows][2];
#pragma GCC unroll 12
  for (int r = 0; r < Rows; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_ps();
  for (int p = 0; p < depth; ++p) {
    const __m512 b0 = _mm512_load_ps(panel + p * kCols);
    const __m512 b1 = _mm512_load_ps(panel + p * kCols + 16);
#pragma GCC unroll 12
    for (int r = 0; r < Rows; ++r) {
      const __m512 ar = _mm512_set1_ps(a[static_cast<std::ptrdiff_t>(r) * lda + p]);
      acc[r][0] = _mm512_fmadd_ps(ar, b0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_ps(ar, b1, acc[r][1]);
    }
  }
  // The columns to store, as masks of the two vectors (all ones but in the last panel).
  const __mmask16 mask0 = width >= 16 ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << width) - 1);
  const __mmask16 mask1 = width >= 32  ? static_cast<__mmask16>(0xffff)
                          : width > 16 ? static_cast<__mmask16>((1u << (width - 16)) - 1)
                                       : static_cast<__mmask16>(0);
#pragma GCC unroll 12
  for (int r = 0; r < Rows; ++r) {
    float* out = c + static_cast<std::ptrdiff_t>(r) * ldc;
    const __m512 base0 = _mm512_maskz_loadu_ps(mask0, bias ? bias : out);
    const __m512 base1 = _mm512_maskz_loadu_ps(mask1, bias ? bias + 16 : out + 16);
    _mm512_mask_storeu_ps(out, mask0, _mm512_add_ps(acc[r][0], base0));
    _mm512_mask_storeu_ps(out + 16, mask1, _mm512_add_ps(acc[r][1], base1));
  }
}

VITA_AVX512 void micro_kernel_rows(int rows, int depth, const float* a, int lda, const float* panel, const float* bias,
                                   float* c, int ldc, int width) {
  switch (rows) {
    case 12: micro_kernel<12>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 11: micro_kernel<11>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 10: micro_kernel<10>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 9: micro_kernel<9>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 8: micro_kernel<8>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 7: micro_kernel<7>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 6: micro_kernel<6>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 5: micro_kernel<5>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 4: micro_kernel<4>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 3: micro_kernel<3>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 2: micro_kernel<2>(depth, a, lda, panel, bias, c, ldc, width); break;
    default: micro_kernel<1>(depth, a, lda, panel, bias, c, ldc, width); break;
  }
}

}  // namespace

std::size_t gemm_scratch_floats(int n) {
  // One block of packed b, and room to align it to 64 bytes.
  return static_cast<std::size_t>(kDepth) * static_cast<std::size_t>((n + kCols - 1) / kCols * kCols) + 16;
}

VITA_AVX512 void gemm_bias(const float* a, int m, int k, const float* b, int n, const float* bias, float* c,
                           float* scratch) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    for (int i = 0; i < m; ++i) std::memcpy(c + static_cast<std::size_t>(i) * n, bias, sizeof(float) * n);
    return;
  }
  // _mm512_load_ps needs the panels on 64-byte boundaries.
  const auto address = reinterpret_cast<std::uintptr_t>(scratch);
  float* packed = reinterpret_cast<float*>((address + 63) & ~static_cast<std::uintptr_t>(63));
  const int panels = (n + kCols - 1) / kCols;
  for (int p0 = 0; p0 < k; p0 += kDepth) {
    const int depth = min_int(kDepth, k - p0);
    pack_panels(b, n, p0, depth, kCols, packed);
    const float* block_bias = p0 == 0 ? bias : nullptr;
    for (int i0 = 0; i0 < m; i0 += kBlockRows) {
      const int block_rows = min_int(kBlockRows, m - i0);
      for (int panel = 0; panel < panels; ++panel) {
        const int j0 = panel * kCols;
        const int width = min_int(kCols, n - j0);
        const float* panel_data = packed + static_cast<std::size_t>(panel) * depth * kCols;
        for (int i = i0; i < i0 + block_rows; i += kRows)
          micro_kernel_rows(min_int(kRows, i0 + block_rows - i), depth, a + static_cast<std::size_t>(i) * k + p0, k,
                            panel_data, block_bias ? block_bias + j0 : nullptr,
                            c + static_cast<std::size_t>(i) * n + j0, n, width);
      }
    }
  }
}

}  // namespace vita::face_net::kernels::avx512
