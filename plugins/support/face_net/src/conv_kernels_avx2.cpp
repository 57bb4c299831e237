// AVX2+FMA kernels for face-api's convolutions (conv_kernels.hpp says why they live here).
//
// Rules for this file, so that no AVX instruction can leak into code a baseline CPU runs:
// every function that uses AVX carries VITA_AVX2 and has internal linkage or is one of the
// entry points declared in conv_kernels.hpp; no Eigen and no standard-library templates are
// instantiated here (only <immintrin.h>'s intrinsics, which GCC provides for target-attributed
// functions without -mavx2); no lambdas (GCC does not give a lambda its enclosing function's
// target, so one would silently be compiled for the baseline or refuse to inline intrinsics).
#include "vita_face_net/conv_kernels.hpp"

#include <immintrin.h>
#include <cstdint>
#include <cstring>

#define VITA_AVX2 __attribute__((target("avx2,fma")))

namespace vita::face_net::kernels::avx2 {

namespace {

// The product's blocking. A micro-kernel computes kRows x kCols outputs in 12 of the 16 ymm
// registers (6 rows x 2 vectors of 8), reading one broadcast of `a` per row and two vectors of
// the packed `b` per step of k: 12 FMAs for 8 loads. kDepth steps of k at a time keep one
// packed panel of b (kDepth x kCols floats, 16 KB) in L1 while it is swept over kBlockRows
// rows of a (96 KB at kDepth 256, in L2).
constexpr int kRows = 6;
constexpr int kCols = 16;
constexpr int kDepth = 256;
constexpr int kBlockRows = 96;  // a multiple of kRows

int min_int(int x, int y) { return x < y ? x : y; }
// Rows x kCols outputs at c: c = a * panel (+ bias when `bias` is given, the first block of k;
// else added to what c holds). Only the first `width` columns are stored.
template <int Rows>
VITA_AVX2 void micro_kernel(int depth, const float* a, int lda, const float* panel, const float* bias, float* c,
                            int ldc, int width) {
  // The loops over the rows are unrolled by force: at -O2 GCC would keep acc in memory.
  __m256 acc[Rows][2];
#pragma GCC unroll 6
  for (int r = 0; r < Rows; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_ps();
  for (int p = 0; p < depth; ++p) {
    const __m256 b0 = _mm256_load_ps(panel + p * kCols);
    const __m256 b1 = _mm256_load_ps(panel + p * kCols + 8);
#pragma GCC unroll 6
    for (int r = 0; r < Rows; ++r) {
      const __m256 ar = _mm256_broadcast_ss(a + static_cast<std::ptrdiff_t>(r) * lda + p);
      acc[r][0] = _mm256_fmadd_ps(ar, b0, acc[r][0]);
      acc[r][1] = _mm256_fmadd_ps(ar, b1, acc[r][1]);
    }
  }
  if (width == kCols) {
#pragma GCC unroll 6
    for (int r = 0; r < Rows; ++r) {
      float* out = c + static_cast<std::ptrdiff_t>(r) * ldc;
      const __m256 base0 = bias ? _mm256_loadu_ps(bias) : _mm256_loadu_ps(out);
      const __m256 base1 = bias ? _mm256_loadu_ps(bias + 8) : _mm256_loadu_ps(out + 8);
      _mm256_storeu_ps(out, _mm256_add_ps(acc[r][0], base0));
      _mm256_storeu_ps(out + 8, _mm256_add_ps(acc[r][1], base1));
    }
    return;
  }
  // The last, narrower panel: through a buffer, column by column.
  alignas(32) float tile[kCols];
#pragma GCC unroll 6
  for (int r = 0; r < Rows; ++r) {
    float* out = c + static_cast<std::ptrdiff_t>(r) * ldc;
    _mm256_store_ps(tile, acc[r][0]);
    _mm256_store_ps(tile + 8, acc[r][1]);
    for (int j = 0; j < width; ++j) out[j] = tile[j] + (bias ? bias[j] : out[j]);
  }
}

VITA_AVX2 void micro_kernel_rows(int rows, int depth, const float* a, int lda, const float* panel, const float* bias,
                                 float* c, int ldc, int width) {
  switch (rows) {
    case 6: micro_kernel<6>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 5: micro_kernel<5>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 4: micro_kernel<4>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 3: micro_kernel<3>(depth, a, lda, panel, bias, c, ldc, width); break;
    case 2: micro_kernel<2>(depth, a, lda, panel, bias, c, ldc, width); break;
    default: micro_kernel<1>(depth, a, lda, panel, bias, c, ldc, width); break;
  }
}

// One output pixel of the depthwise convolution whose window is cut by the map's edge: only the
// taps inside (ky in [ky0, ky1), kx in [kx0, kx1)).
VITA_AVX2 void depthwise_edge_pixel(const float* in, int w, int c, const float* filter, int iy0, int ix0, int ky0,
                                    int ky1, int kx0, int kx1, float* out) {
  int ch = 0;
  for (; ch + 8 <= c; ch += 8) {
    __m256 acc = _mm256_setzero_ps();
    for (int ky = ky0; ky < ky1; ++ky)
      for (int kx = kx0; kx < kx1; ++kx) {
        const float* src = in + (static_cast<std::ptrdiff_t>(iy0 + ky) * w + ix0 + kx) * c + ch;
        acc = _mm256_fmadd_ps(_mm256_loadu_ps(src), _mm256_loadu_ps(filter + (ky * 3 + kx) * c + ch), acc);
      }
    _mm256_storeu_ps(out + ch, acc);
  }
  for (; ch < c; ++ch) {
    float acc = 0.0f;
    for (int ky = ky0; ky < ky1; ++ky)
      for (int kx = kx0; kx < kx1; ++kx)
        acc += in[(static_cast<std::ptrdiff_t>(iy0 + ky) * w + ix0 + kx) * c + ch] * filter[(ky * 3 + kx) * c + ch];
    out[ch] = acc;
  }
}

}  // namespace

std::size_t gemm_scratch_floats(int n) {
  // One block of packed b, and room to align it to 32 bytes.
  return static_cast<std::size_t>(kDepth) * static_cast<std::size_t>((n + kCols - 1) / kCols * kCols) + 8;
}

VITA_AVX2 void gemm_bias(const float* a, int m, int k, const float* b, int n, const float* bias, float* c,
                         float* scratch) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    for (int i = 0; i < m; ++i) std::memcpy(c + static_cast<std::size_t>(i) * n, bias, sizeof(float) * n);
    return;
  }
  // _mm256_load_ps needs the panels on 32-byte boundaries.
  const auto address = reinterpret_cast<std::uintptr_t>(scratch);
  float* packed = reinterpret_cast<float*>((address + 31) & ~static_cast<std::uintptr_t>(31));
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

VITA_AVX2 void depthwise3x3(const float* in, int h, int w, int c, const float* filter, int stride, int pad_y, int pad_x,
                            int oh, int ow, float* out) {
  // Output columns whose three taps all fall inside a row: ox * stride - pad_x >= 0 and
  // ox * stride - pad_x + 2 <= w - 1.
  const int ox_lo = min_int((pad_x + stride - 1) / stride, ow);
  int ox_hi = w - 3 + pad_x >= 0 ? (w - 3 + pad_x) / stride + 1 : 0;
  ox_hi = ox_hi < ox_lo ? ox_lo : min_int(ox_hi, ow);
  const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(w) * c;
  const int vector_channels = c / 8 * 8;
  for (int oy = 0; oy < oh; ++oy) {
    const int iy0 = oy * stride - pad_y;
    float* out_row = out + static_cast<std::ptrdiff_t>(oy) * ow * c;
    const int ky0 = iy0 < 0 ? -iy0 : 0;
    const int ky1 = iy0 + 3 > h ? h - iy0 : 3;
    const bool whole_rows = ky0 == 0 && ky1 == 3;
    for (int ox = 0; ox < ow; ++ox) {
      if (whole_rows && ox >= ox_lo && ox < ox_hi) {
        ox = ox_hi - 1;  // the interior of this row is done below
        continue;
      }
      const int ix0 = ox * stride - pad_x;
      depthwise_edge_pixel(in, w, c, filter, iy0, ix0, ky0, ky1 > ky0 ? ky1 : ky0, ix0 < 0 ? -ix0 : 0,
                           ix0 + 3 > w ? w - ix0 : 3, out_row + static_cast<std::ptrdiff_t>(ox) * c);
    }
    if (!whole_rows || ox_lo >= ox_hi) continue;
    // The interior. Up to 32 channels, a pixel is at most two cache lines: eight channels at
    // a time, their nine taps held in registers, along the whole row. With more channels
    // that walk would step a kilobyte or more per pixel and miss the cache on every tap, so
    // the loop goes pixel by pixel instead, through all channels, and reloads the taps (which
    // stay in L1). Measured on face-api's layer shapes (vita_bench's kernels section).
    if (c > 32) {
      for (int ox = ox_lo; ox < ox_hi; ++ox) {
        const float* p0 =
            in + static_cast<std::ptrdiff_t>(iy0) * row + static_cast<std::ptrdiff_t>(ox * stride - pad_x) * c;
        float* o = out_row + static_cast<std::ptrdiff_t>(ox) * c;
        for (int ch = 0; ch < vector_channels; ch += 8) {
          const float* p = p0 + ch;
          const float* f = filter + ch;
          __m256 top = _mm256_mul_ps(_mm256_loadu_ps(p), _mm256_loadu_ps(f));
          __m256 middle = _mm256_mul_ps(_mm256_loadu_ps(p + row), _mm256_loadu_ps(f + 3 * c));
          __m256 bottom = _mm256_mul_ps(_mm256_loadu_ps(p + 2 * row), _mm256_loadu_ps(f + 6 * c));
          top = _mm256_fmadd_ps(_mm256_loadu_ps(p + c), _mm256_loadu_ps(f + c), top);
          middle = _mm256_fmadd_ps(_mm256_loadu_ps(p + row + c), _mm256_loadu_ps(f + 4 * c), middle);
          bottom = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * row + c), _mm256_loadu_ps(f + 7 * c), bottom);
          top = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * c), _mm256_loadu_ps(f + 2 * c), top);
          middle = _mm256_fmadd_ps(_mm256_loadu_ps(p + row + 2 * c), _mm256_loadu_ps(f + 5 * c), middle);
          bottom = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * row + 2 * c), _mm256_loadu_ps(f + 8 * c), bottom);
          _mm256_storeu_ps(o + ch, _mm256_add_ps(_mm256_add_ps(top, middle), bottom));
        }
      }
    } else {
      for (int ch = 0; ch < vector_channels; ch += 8) {
        const __m256 f0 = _mm256_loadu_ps(filter + 0 * c + ch), f1 = _mm256_loadu_ps(filter + 1 * c + ch),
                     f2 = _mm256_loadu_ps(filter + 2 * c + ch), f3 = _mm256_loadu_ps(filter + 3 * c + ch),
                     f4 = _mm256_loadu_ps(filter + 4 * c + ch), f5 = _mm256_loadu_ps(filter + 5 * c + ch),
                     f6 = _mm256_loadu_ps(filter + 6 * c + ch), f7 = _mm256_loadu_ps(filter + 7 * c + ch),
                     f8 = _mm256_loadu_ps(filter + 8 * c + ch);
        for (int ox = ox_lo; ox < ox_hi; ++ox) {
          const float* p =
              in + static_cast<std::ptrdiff_t>(iy0) * row + static_cast<std::ptrdiff_t>(ox * stride - pad_x) * c + ch;
          // Three independent sums, one per filter row, so the FMAs do not wait on each other.
          __m256 top = _mm256_mul_ps(_mm256_loadu_ps(p), f0);
          __m256 middle = _mm256_mul_ps(_mm256_loadu_ps(p + row), f3);
          __m256 bottom = _mm256_mul_ps(_mm256_loadu_ps(p + 2 * row), f6);
          top = _mm256_fmadd_ps(_mm256_loadu_ps(p + c), f1, top);
          middle = _mm256_fmadd_ps(_mm256_loadu_ps(p + row + c), f4, middle);
          bottom = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * row + c), f7, bottom);
          top = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * c), f2, top);
          middle = _mm256_fmadd_ps(_mm256_loadu_ps(p + row + 2 * c), f5, middle);
          bottom = _mm256_fmadd_ps(_mm256_loadu_ps(p + 2 * row + 2 * c), f8, bottom);
          _mm256_storeu_ps(out_row + static_cast<std::ptrdiff_t>(ox) * c + ch,
                           _mm256_add_ps(_mm256_add_ps(top, middle), bottom));
        }
      }
    }
    for (int ch = vector_channels; ch < c; ++ch)
      for (int ox = ox_lo; ox < ox_hi; ++ox) {
        const float* p =
            in + static_cast<std::ptrdiff_t>(iy0) * row + static_cast<std::ptrdiff_t>(ox * stride - pad_x) * c + ch;
        float acc = 0.0f;
        for (int ky = 0; ky < 3; ++ky)
          for (int kx = 0; kx < 3; ++kx) acc += p[ky * row + kx * c] * filter[(ky * 3 + kx) * c + ch];
        out_row[static_cast<std::ptrdiff_t>(ox) * c + ch] = acc;
      }
  }
}

}  // namespace vita::face_net::kernels::avx2
