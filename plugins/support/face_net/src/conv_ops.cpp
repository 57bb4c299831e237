#include "vita_face_net/conv_ops.hpp"

#include "vita_face_net/conv_kernels.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vita::face_net {

namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Calls visit(tap, iy, ix) for each of the nine taps of the 3x3 window of output pixel
// (oy, ox) that falls inside the h x w input ('same' padding; taps in the padding are zeros
// and skipped). tap = ky * 3 + kx, the filter's row-major order.
template <typename Visit>
void for_each_tap(int h, int w, int stride, int pad_y, int pad_x, int oy, int ox, Visit&& visit) {
  for (int ky = 0; ky < 3; ++ky) {
    const int iy = oy * stride + ky - pad_y;
    if (iy < 0 || iy >= h) continue;
    for (int kx = 0; kx < 3; ++kx) {
      const int ix = ox * stride + kx - pad_x;
      if (ix < 0 || ix >= w) continue;
      visit(ky * 3 + kx, iy, ix);
    }
  }
}

}  // namespace

int same_pad_before(int in, int out, int stride, int kernel) {
  const int total = std::max((out - 1) * stride + kernel - in, 0);
  return total / 2;
}

int same_out(int in, int stride) { return (in + stride - 1) / stride; }

void depthwise3x3(const float* in, int h, int w, int c, const float* filter, int stride, float* out) {
  const int oh = same_out(h, stride), ow = same_out(w, stride);
  const int pad_y = same_pad_before(h, oh, stride, 3), pad_x = same_pad_before(w, ow, stride, 3);
  if (kernels::active_isa() >= kernels::Isa::avx2_fma) {
    kernels::avx2::depthwise3x3(in, h, w, c, filter, stride, pad_y, pad_x, oh, ow, out);
    return;
  }
  std::fill(out, out + static_cast<std::size_t>(oh) * ow * c, 0.0f);
  for (int oy = 0; oy < oh; ++oy) {
    for (int ox = 0; ox < ow; ++ox) {
      Eigen::Map<Eigen::ArrayXf> acc(out + (static_cast<std::size_t>(oy) * ow + ox) * c, c);
      for_each_tap(h, w, stride, pad_y, pad_x, oy, ox, [&](int tap, int iy, int ix) {
        // An Eigen array, so the channel loop is vectorised whatever the optimisation level.
        acc += Eigen::Map<const Eigen::ArrayXf>(in + (static_cast<std::size_t>(iy) * w + ix) * c, c) *
               Eigen::Map<const Eigen::ArrayXf>(filter + tap * c, c);
      });
    }
  }
}

void patches3x3(const float* in, int h, int w, int c, int stride, std::vector<float>& rows) {
  const int oh = same_out(h, stride), ow = same_out(w, stride);
  const int pad_y = same_pad_before(h, oh, stride, 3), pad_x = same_pad_before(w, ow, stride, 3);
  const std::size_t row_size = static_cast<std::size_t>(9) * c;
  rows.assign(static_cast<std::size_t>(oh) * ow * row_size, 0.0f);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox) {
      float* row = &rows[(static_cast<std::size_t>(oy) * ow + ox) * row_size];
      const int ix0 = ox * stride - pad_x;
      if (ix0 >= 0 && ix0 + 3 <= w) {
        // The window's three columns are inside: each of its rows is 3 * c contiguous floats
        // of the HWC input, one copy instead of three.
        for (int ky = 0; ky < 3; ++ky) {
          const int iy = oy * stride + ky - pad_y;
          if (iy < 0 || iy >= h) continue;
          const float* src = in + (static_cast<std::size_t>(iy) * w + ix0) * c;
          std::copy(src, src + 3 * c, row + ky * 3 * c);
        }
        continue;
      }
      for_each_tap(h, w, stride, pad_y, pad_x, oy, ox, [&](int tap, int iy, int ix) {
        const float* src = in + (static_cast<std::size_t>(iy) * w + ix) * c;
        std::copy(src, src + c, row + tap * c);
      });
    }
}

void matmul_bias(const float* in, int pixels, int k, const Tensor& weights, const Tensor& bias, float* out) {
  const int cout = static_cast<int>(bias.values.size());
  // The packed panels of `weights`, per thread: the networks run on their caller's thread.
  thread_local std::vector<float> scratch;
  switch (kernels::active_isa()) {
    case kernels::Isa::avx512:
      scratch.resize(kernels::avx512::gemm_scratch_floats(cout));
      kernels::avx512::gemm_bias(in, pixels, k, weights.values.data(), cout, bias.values.data(), out, scratch.data());
      return;
    case kernels::Isa::avx2_fma:
      scratch.resize(kernels::avx2::gemm_scratch_floats(cout));
      kernels::avx2::gemm_bias(in, pixels, k, weights.values.data(), cout, bias.values.data(), out, scratch.data());
      return;
    case kernels::Isa::generic: break;
  }
  Eigen::Map<const RowMatrix> a(in, pixels, k);
  Eigen::Map<const RowMatrix> b(weights.values.data(), k, cout);
  Eigen::Map<const Eigen::RowVectorXf> bv(bias.values.data(), cout);
  Eigen::Map<RowMatrix> o(out, pixels, cout);
  o.noalias() = a * b;
  o.rowwise() += bv;
}

std::vector<float> square_resize(const RgbImage& image, int side_out, bool centre) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw std::invalid_argument("square_resize: a " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                                " image needs width*height*3 pixel values, got " + std::to_string(image.pixels.size()));
  // The short side gets d zero rows or columns: centred, Math.round(d / 2) after the image
  // and the rest before it; otherwise all after it.
  const int side = std::max(image.width, image.height);
  const int d = std::abs(image.width - image.height);
  const int before = centre ? d - (d + 1) / 2 : 0;
  const int x0 = image.width < image.height ? before : 0;
  const int y0 = image.height < image.width ? before : 0;
  auto padded = [&](int y, int x, int c) -> float {
    const int sx = x - x0, sy = y - y0;
    if (sx < 0 || sy < 0 || sx >= image.width || sy >= image.height) return 0.0f;
    return image.pixels[(static_cast<std::size_t>(sy) * image.width + sx) * 3 + c];
  };
  std::vector<float> out(static_cast<std::size_t>(side_out) * side_out * 3);
  // tf.image.resizeBilinear without align_corners or half-pixel centres: source = dst * ratio,
  // interpolated horizontally first, in double precision as the JS kernel does.
  const double ratio = static_cast<double>(side) / side_out;
  for (int r = 0; r < side_out; ++r) {
    const double sy = ratio * r;
    const int y_lo = std::max(0, static_cast<int>(std::floor(sy)));
    const int y_hi = std::min(side - 1, static_cast<int>(std::ceil(sy)));
    const double fy = sy - y_lo;
    for (int col = 0; col < side_out; ++col) {
      const double sx = ratio * col;
      const int x_lo = std::max(0, static_cast<int>(std::floor(sx)));
      const int x_hi = std::min(side - 1, static_cast<int>(std::ceil(sx)));
      const double fx = sx - x_lo;
      for (int c = 0; c < 3; ++c) {
        const double top_left = padded(y_lo, x_lo, c), top_right = padded(y_lo, x_hi, c);
        const double bottom_left = padded(y_hi, x_lo, c), bottom_right = padded(y_hi, x_hi, c);
        const double top = top_left + (top_right - top_left) * fx;
        const double bottom = bottom_left + (bottom_right - bottom_left) * fx;
        out[(static_cast<std::size_t>(r) * side_out + col) * 3 + c] = static_cast<float>(top + (bottom - top) * fy);
      }
    }
  }
  return out;
}

void max_pool2x2(const float* in, int h, int w, int c, int stride, float* out) {
  const int oh = same_out(h, stride), ow = same_out(w, stride);
  for (int oy = 0; oy < oh; ++oy) {
    const int y0 = oy * stride, y1 = std::min(y0 + 1, h - 1);
    for (int ox = 0; ox < ow; ++ox) {
      const int x0 = ox * stride, x1 = std::min(x0 + 1, w - 1);
      auto at = [&](int y, int x) {
        return Eigen::Map<const Eigen::ArrayXf>(in + (static_cast<std::size_t>(y) * w + x) * c, c);
      };
      // A clipped window repeats its edge pixel, which leaves the maximum unchanged.
      Eigen::Map<Eigen::ArrayXf>(out + (static_cast<std::size_t>(oy) * ow + ox) * c, c) =
          at(y0, x0).max(at(y0, x1)).max(at(y1, x0).max(at(y1, x1)));
    }
  }
}

void leaky_relu(float* values, std::size_t count) {
  Eigen::Map<Eigen::ArrayXf> x(values, static_cast<Eigen::Index>(count));
  // float32 of 0.1, the scalar face-api multiplies by.
  constexpr float kSlope = 0.10000000149011612f;
  x = (x - x * kSlope).max(0.0f) + x * kSlope;
}

}  // namespace vita::face_net
