// The instruction-set-specific kernels behind conv_ops.hpp's depthwise3x3 and matmul_bias, and
// the runtime choice between them.
//
// The project is built for baseline x86-64 (SSE2), so Eigen's products there run at SSE2 speed.
// On a CPU with AVX2 and FMA (or AVX-512), conv_ops calls the hand-written kernels below
// instead. They are compiled in their own files (conv_kernels_avx2.cpp, _avx512.cpp) with
// `__attribute__((target(...)))` on each function and no Eigen (nor any other template
// library) inside them. Not -mavx2 on the files: that would also compile every inline function
// and template the file instantiates (Eigen's, the standard library's) with AVX2, and the
// linker keeps one copy of each such weak symbol, which could be the AVX2 one, run on a CPU
// without it. A target attribute applies to the function it is written on only; what that
// calls out of line is the ordinary baseline copy. Raw float pointers are all that crosses
// between the two worlds, so no Eigen allocation (whose alignment depends on the ISA) is made
// on one side and freed on the other.
#pragma once

#include <cstddef>
#include <string>

namespace vita::face_net::kernels {

// Ordered: each set needs what the one before it needs, and more.
enum class Isa {
  generic,   // Eigen at the build's baseline ISA (SSE2 on x86-64): any CPU
  avx2_fma,  // conv_kernels_avx2.cpp: x86-64 with AVX2 and FMA, enabled by the OS
  avx512,    // the AVX-512F product of conv_kernels_avx512.cpp, the AVX2 depthwise kernel
};

// "generic", "avx2_fma" or "avx512".
const char* isa_name(Isa isa);

// The best kernels this CPU can run: avx512 when it reports AVX-512F as well as AVX2 and FMA,
// avx2_fma with AVX2 and FMA, else generic (__builtin_cpu_supports also checks that the OS
// saves the wider registers).
Isa detected_isa();

// The kernels conv_ops uses. At first use: isa_from_setting(VITA_FACE_KERNELS), so the
// environment can hold a process to lesser kernels (to compare them, or if one misbehaves).
Isa active_isa();

// What a value of VITA_FACE_KERNELS asks for: "auto" or "" for detected_isa(); "generic",
// "avx2_fma" or "avx512" for at most that set (the detected one if it is less). Anything
// else throws std::invalid_argument naming the variable and the value.
Isa isa_from_setting(const std::string& value);

// Chooses the kernels from now on (tests run every set on one machine with it). Asking for a
// set beyond detected_isa() throws std::invalid_argument: it would crash with SIGILL.
void set_active_isa(Isa isa);

// Copies rows [p0, p0 + depth) of b (k x n, row-major) into panels of `width` columns for the
// products below: panel j holds depth x width floats, row-major, the columns past n as zeros
// (so a micro-kernel never tests for the last columns; their results are not stored).
// Baseline code: a copy gains nothing from wider vectors.
void pack_panels(const float* b, int n, int p0, int depth, int width, float* packed);

// The AVX2+FMA kernels. Call them only when detected_isa() is avx2_fma or better.
namespace avx2 {

// Floats of scratch that gemm_bias needs for a product with n output columns.
std::size_t gemm_scratch_floats(int n);

// c (m x n) = a (m x k) * b (k x n) + bias [n], all row-major and densely packed.
// `scratch` holds gemm_scratch_floats(n) floats (any alignment).
void gemm_bias(const float* a, int m, int k, const float* b, int n, const float* bias, float* c, float* scratch);

// A 3x3 depthwise convolution on an HWC map (h x w x c), multiplier 1: out (oh x ow x c),
// out[oy][ox][ch] = sum over the taps inside the input of
// in[oy * stride + ky - pad_y][ox * stride + kx - pad_x][ch] * filter[ky][kx][ch].
void depthwise3x3(const float* in, int h, int w, int c, const float* filter, int stride, int pad_y, int pad_x, int oh,
                  int ow, float* out);

}  // namespace avx2

// The AVX-512F product. Call it only when detected_isa() is avx512.
namespace avx512 {

// As avx2::gemm_scratch_floats and avx2::gemm_bias.
std::size_t gemm_scratch_floats(int n);
void gemm_bias(const float* a, int m, int k, const float* b, int n, const float* bias, float* c, float* scratch);

}  // namespace avx512

}  // namespace vita::face_net::kernels
