// The convolution kernels face-api's networks are made of, on HWC float buffers (one image,
// channels last, as TensorFlow.js lays out a batch of one), shared by the expression network
// and the SSD MobileNet v1 face detector. Padding is TensorFlow's 'same'.
#pragma once

#include "vita_face_net/expression_net.hpp"

#include <cstddef>
#include <vector>

namespace vita::face_net {

// TensorFlow's 'same' padding: the output side for a stride, and how many zero rows (or
// columns) go before the input (the odd one goes after).
int same_out(int in, int stride);
int same_pad_before(int in, int out, int stride, int kernel);

// 3x3 depthwise convolution (multiplier 1), 'same' padding. `filter` is [3, 3, C] (TensorFlow's
// [3, 3, C, 1]); `out` receives same_out(h) * same_out(w) * c values.
void depthwise3x3(const float* in, int h, int w, int c, const float* filter, int stride, float* out);

// The 3x3 patches of a 'same' convolution as rows: one row of 9 * c values per output pixel,
// ordered (ky, kx, channel) like an HWIO filter flattened to [9 * c, Cout], zeros outside.
void patches3x3(const float* in, int h, int w, int c, int stride, std::vector<float>& rows);

// out (pixels x Cout) = in (pixels x K) * weights (K x Cout, row-major: a 1x1 filter
// [1, 1, K, Cout] or a flattened 3x3 one [3, 3, C, Cout], K = 9 C) + bias [Cout].
void matmul_bias(const float* in, int pixels, int k, const Tensor& weights, const Tensor& bias, float* out);

// TensorFlow.js's padToSquare and tf.image.resizeBilinear (align_corners and
// half_pixel_centers false) in one step: the image padded with zeros to a square (centred,
// the odd row or column after the image, or all of the padding after it when `centre` is
// false), then resized to side x side. Returns side * side * 3 floats in 0..255, HWC.
std::vector<float> square_resize(const RgbImage& image, int side, bool centre);

// TensorFlow's 2x2 max-pool with 'same' padding, where the padding never wins: stride 2 gives
// same_out(h, 2) x same_out(w, 2), stride 1 keeps the size (each window reaches one pixel right
// and down, clipped at the far edges). `out` receives that many pixels * c values.
void max_pool2x2(const float* in, int h, int w, int c, int stride, float* out);

// face-api's leaky ReLU (slope 0.1 below zero), in place, computed the way face-api writes it
// (min = 0.1 x; relu(x - min) + min) so that float rounding matches the reference.
void leaky_relu(float* values, std::size_t count);

}  // namespace vita::face_net
