#include "vita_face_net/tiny_face_detector.hpp"

#include "vita_face_net/conv_ops.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace vita::face_net {

namespace {

// face-api's TinyFaceDetector configuration (tinyFaceDetector/const.ts and the constructor).
constexpr std::array<int, 7> kChannels = {3, 16, 32, 64, 128, 256, 512};
constexpr std::array<float, 3> kMeanRgb = {117.001f, 114.697f, 97.404f};
constexpr std::array<std::array<double, 2>, kTinyFaceAnchors> kAnchors = {
    {{1.603231, 2.094468}, {6.041143, 7.080126}, {2.882459, 3.518061}, {4.266906, 5.178857}, {9.041765, 10.66308}}};
constexpr int kOutputChannels = kTinyFaceAnchors * kTinyFaceBoxEncoding;

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// The 3x3 patches of one output row of a 'valid' convolution (stride 1) as rows of 9 * c values,
// ordered (ky, kx, channel) like the flattened HWIO filter: w - 2 rows for output row `oy`.
void valid_patch_row(const float* in, int w, int c, int oy, float* rows) {
  const std::size_t row_size = static_cast<std::size_t>(9) * c;
  for (int ox = 0; ox < w - 2; ++ox)
    for (int ky = 0; ky < 3; ++ky) {
      // The three taps of a filter row are adjacent pixels, so one copy of 3 * c values.
      const float* src = in + (static_cast<std::size_t>(oy + ky) * w + ox) * c;
      std::copy(src, src + 3 * c, rows + ox * row_size + ky * 3 * c);
    }
}

void check_input_size(int input_size) {
  if (input_size < 32 || input_size % 32 != 0)
    throw std::invalid_argument("tiny face detector input_size must be a multiple of 32 (at least 32), got " +
                                std::to_string(input_size));
}

}  // namespace

int tiny_face_cells(int input_size) {
  int side = input_size - 2;
  for (int i = 0; i < 5; ++i) side = same_out(side, 2);
  return side;
}

std::vector<float> tiny_face_preprocess(const RgbImage& image, int input_size) {
  check_input_size(input_size);
  std::vector<float> input = square_resize(image, input_size, /*centre=*/false);
  // normalize(x, meanRgb) then div(255), in float32 as tfjs computes them.
  for (std::size_t i = 0; i < input.size(); ++i) input[i] = (input[i] - kMeanRgb[i % 3]) / 255.0f;
  return input;
}

TinyFaceDetector TinyFaceDetector::load(const std::filesystem::path& model_dir) {
  return load_model<TinyFaceDetector>(model_dir, kTinyFaceManifest, "tiny face detector",
                                      [](const std::map<std::string, Tensor>& w) { return from_weights(w); });
}

TinyFaceDetector TinyFaceDetector::from_weights(const std::map<std::string, Tensor>& weights) {
  TinyFaceDetector net;
  net.conv0_weights_ = require_weight(weights, "conv0/filters", {3, 3, kChannels[0], kChannels[1]});
  net.conv0_bias_ = require_weight(weights, "conv0/bias", {kChannels[1]});
  for (int i = 1; i <= 5; ++i) {
    const std::string prefix = "conv" + std::to_string(i);
    const int cin = kChannels[i], cout = kChannels[i + 1];
    SeparableConv& s = net.separable_[i - 1];
    // [3, 3, Cin, 1] is already the [tap, channel] layout depthwise3x3 reads, and
    // [1, 1, Cin, Cout] the [K, Cout] one matmul_bias reads.
    s.depthwise = require_weight(weights, prefix + "/depthwise_filter", {3, 3, cin, 1});
    s.pointwise = require_weight(weights, prefix + "/pointwise_filter", {1, 1, cin, cout});
    s.bias = require_weight(weights, prefix + "/bias", {cout});
  }
  net.conv8_weights_ = require_weight(weights, "conv8/filters", {1, 1, kChannels[6], kOutputChannels});
  net.conv8_bias_ = require_weight(weights, "conv8/bias", {kOutputChannels});
  return net;
}

TinyFaceDetector::Output TinyFaceDetector::forward(const std::vector<float>& input, int input_size) {
  if (conv0_bias_.values.empty())
    throw std::logic_error("TinyFaceDetector: no weights loaded (use load or from_weights)");
  check_input_size(input_size);
  if (input.size() != static_cast<std::size_t>(input_size) * input_size * 3)
    throw std::invalid_argument("TinyFaceDetector::forward: expected " + std::to_string(input_size) + "*" +
                                std::to_string(input_size) + "*3 values, got " + std::to_string(input.size()));
  // conv0: 3x3 'valid', bias, leaky ReLU, then a 2x2 max-pool with stride 2, two convolution
  // rows at a time: its output at 512 (510 x 510 x 16 floats, 16 MB) then never leaves the
  // cache. Measured at 512 against a patch matrix for the whole image followed by a separate
  // leaky ReLU and pool: about half the time (the layer is still ~40% of the forward pass:
  // 112 M of its 320 M multiply-adds).
  constexpr int kConv0Out = kChannels[1];
  using Pixel0 = Eigen::Array<float, kConv0Out, 1>;
  const int conv_side = input_size - 2;
  int side = same_out(conv_side, 2), channels = kConv0Out;
  a_.resize(static_cast<std::size_t>(side) * side * channels);
  b_.resize(static_cast<std::size_t>(conv_side) * 27);
  depthwise_.resize(static_cast<std::size_t>(2) * conv_side * kConv0Out);
  for (int py = 0; py < side; ++py) {
    // The pool's window is clipped at the far edge: an odd side leaves one row for the last.
    const int rows = std::min(2, conv_side - 2 * py);
    for (int r = 0; r < rows; ++r) {
      float* conv_row = depthwise_.data() + static_cast<std::size_t>(r) * conv_side * kConv0Out;
      valid_patch_row(input.data(), input_size, 3, 2 * py + r, b_.data());
      matmul_bias(b_.data(), conv_side, 27, conv0_weights_, conv0_bias_, conv_row);
      leaky_relu(conv_row, static_cast<std::size_t>(conv_side) * kConv0Out);
    }
    for (int px = 0; px < side; ++px) {
      const int x0 = 2 * px, x1 = std::min(x0 + 1, conv_side - 1);
      auto at = [&](int r, int x) {
        return Eigen::Map<const Pixel0>(depthwise_.data() + (static_cast<std::size_t>(r) * conv_side + x) * kConv0Out);
      };
      Eigen::Map<Pixel0> out(a_.data() + (static_cast<std::size_t>(py) * side + px) * kConv0Out);
      out = at(0, x0).max(at(0, x1));
      if (rows == 2) out = out.max(at(1, x0).max(at(1, x1)));
    }
  }
  auto pool = [&](int stride) {
    const int pooled = same_out(side, stride);
    b_.resize(static_cast<std::size_t>(pooled) * pooled * channels);
    max_pool2x2(a_.data(), side, side, channels, stride, b_.data());
    side = pooled;
    std::swap(a_, b_);
  };
  // conv1..conv5: tf.pad by 1 then a 'valid' separable convolution is a 'same' one with
  // stride 1; bias, leaky ReLU, max-pool (stride 1 after conv5, which keeps the grid).
  for (int i = 0; i < 5; ++i) {
    const SeparableConv& s = separable_[i];
    const int pixels = side * side;
    depthwise_.resize(static_cast<std::size_t>(pixels) * channels);
    depthwise3x3(a_.data(), side, side, channels, s.depthwise.values.data(), 1, depthwise_.data());
    channels = kChannels[i + 2];
    a_.resize(static_cast<std::size_t>(pixels) * channels);
    matmul_bias(depthwise_.data(), pixels, kChannels[i + 1], s.pointwise, s.bias, a_.data());
    leaky_relu(a_.data(), a_.size());
    pool(i < 4 ? 2 : 1);
  }
  // conv8: 1x1 to the box encodings, no activation.
  Output out;
  out.cells = side;
  out.grid.resize(static_cast<std::size_t>(side) * side * kOutputChannels);
  matmul_bias(a_.data(), side * side, channels, conv8_weights_, conv8_bias_, out.grid.data());
  return out;
}

std::vector<TinyFaceDetection> TinyFaceDetector::detect(const RgbImage& image, const TinyFaceOptions& options) {
  if (!(options.score_threshold > 0 && options.score_threshold < 1))
    throw std::invalid_argument("tiny face detector score_threshold must be between 0 and 1 (exclusive), got " +
                                std::to_string(options.score_threshold));
  const int input_size = options.input_size;
  const Output raw = forward(tiny_face_preprocess(image, input_size), input_size);

  // extractBoxes: boxes relative to the image as it sits in the padded square, so the
  // correction factors stretch them by the square's side over the image's reshaped side.
  const double scale = static_cast<double>(input_size) / std::max(image.width, image.height);
  const double reshaped_w = std::round(image.width * scale), reshaped_h = std::round(image.height * scale);
  const double square = std::max(reshaped_w, reshaped_h);
  const double correction_x = square / reshaped_w, correction_y = square / reshaped_h;
  struct Candidate {
    double left, top, right, bottom, score;
  };
  std::vector<Candidate> candidates;
  const int cells = raw.cells;
  for (int row = 0; row < cells; ++row)
    for (int col = 0; col < cells; ++col)
      for (int anchor = 0; anchor < kTinyFaceAnchors; ++anchor) {
        const float* e = &raw.grid[((static_cast<std::size_t>(row) * cells + col) * kTinyFaceAnchors + anchor) *
                                   kTinyFaceBoxEncoding];
        const double score = sigmoid(e[4]);
        if (!(score > options.score_threshold)) continue;
        const double cx = (col + sigmoid(e[0])) / cells * correction_x;
        const double cy = (row + sigmoid(e[1])) / cells * correction_y;
        const double w = std::exp(static_cast<double>(e[2])) * kAnchors[anchor][0] / cells * correction_x;
        const double h = std::exp(static_cast<double>(e[3])) * kAnchors[anchor][1] / cells * correction_y;
        candidates.push_back({cx - w / 2, cy - h / 2, cx - w / 2 + w, cy - h / 2 + h, score});
      }

  // face-api's nonMaxSuppression: a stable ascending sort by score, then the last (the best;
  // among equal scores the later cell) is picked and every remaining box overlapping it by
  // IoU > 0.4 is dropped, until none remain.
  std::vector<std::size_t> order(candidates.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return candidates[a].score < candidates[b].score; });
  auto iou = [&](const Candidate& a, const Candidate& b) {
    const double w = std::max(0.0, std::min(a.right, b.right) - std::max(a.left, b.left));
    const double h = std::max(0.0, std::min(a.bottom, b.bottom) - std::max(a.top, b.top));
    const double inter = w * h;
    const double area_a = (a.right - a.left) * (a.bottom - a.top), area_b = (b.right - b.left) * (b.bottom - b.top);
    return inter / (area_a + area_b - inter);
  };
  std::vector<TinyFaceDetection> faces;
  while (!order.empty()) {
    const Candidate best = candidates[order.back()];
    order.pop_back();
    std::erase_if(order, [&](std::size_t i) { return iou(best, candidates[i]) > kTinyFaceIouThreshold; });
    TinyFaceDetection d;
    d.x = best.left * image.width;
    d.y = best.top * image.height;
    d.width = (best.right - best.left) * image.width;
    d.height = (best.bottom - best.top) * image.height;
    d.score = best.score;
    faces.push_back(d);
  }
  return faces;
}

}  // namespace vita::face_net
