#include "vita_face_net/ssd_mobilenet.hpp"

#include "vita_face_net/conv_ops.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace vita::face_net {

namespace {

// MobileNet v1's batch norm epsilon as face-api passes it (float32 of 1e-3).
constexpr double kBatchNormEpsilon = 0.0010000000474974513;

// Output channels of the 13 depthwise-separable pairs, and the pairs that halve the map.
constexpr std::array<int, 14> kBackboneChannels = {32,  64,  128, 128, 256, 256,  512,
                                                   512, 512, 512, 512, 512, 1024, 1024};
bool halves(int pair_index) { return pair_index == 2 || pair_index == 4 || pair_index == 6 || pair_index == 12; }

// The extra layers after the backbone: (kernel, cin, cout), strides 1, 2, 1, 2, ...
struct ExtraSpec {
  int kernel, cin, cout;
};
constexpr std::array<ExtraSpec, 8> kExtra = {{{1, 1024, 256},
                                              {3, 256, 512},
                                              {1, 512, 128},
                                              {3, 128, 256},
                                              {1, 256, 128},
                                              {3, 128, 256},
                                              {1, 256, 64},
                                              {3, 64, 128}}};

// Box predictor inputs (channels) and anchors per cell: pair 11, the backbone's output, then
// extra layers 1, 3, 5 and 7.
constexpr std::array<int, 6> kPredictorChannels = {512, 1024, 512, 256, 256, 128};
constexpr std::array<int, 6> kAnchorsPerCell = {3, 6, 6, 6, 6, 6};

float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

}  // namespace

std::vector<float> ssd_preprocess(const RgbImage& image) {
  std::vector<float> input = square_resize(image, kSsdInputSide, /*centre=*/false);
  // tf.sub(tf.div(x, 127.5), 1) in float32.
  for (float& v : input) v = v / 127.5f - 1.0f;
  return input;
}

std::vector<std::size_t> ssd_non_max_suppression(const std::vector<std::array<float, 4>>& boxes,
                                                 const std::vector<float>& scores, int max_results,
                                                 double iou_threshold, double score_threshold) {
  if (boxes.size() != scores.size())
    throw std::invalid_argument("ssd_non_max_suppression: " + std::to_string(boxes.size()) + " boxes but " +
                                std::to_string(scores.size()) + " scores");
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < scores.size(); ++i)
    if (scores[i] > score_threshold) candidates.push_back(i);
  // JavaScript's sort is stable: equal scores keep the anchor order.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](std::size_t a, std::size_t b) { return scores[a] > scores[b]; });
  auto iou = [&](std::size_t i, std::size_t j) {
    const auto& a = boxes[i];
    const auto& b = boxes[j];
    const double ay0 = std::min(a[0], a[2]), ax0 = std::min(a[1], a[3]), ay1 = std::max(a[0], a[2]),
                 ax1 = std::max(a[1], a[3]);
    const double by0 = std::min(b[0], b[2]), bx0 = std::min(b[1], b[3]), by1 = std::max(b[0], b[2]),
                 bx1 = std::max(b[1], b[3]);
    const double area_a = (ay1 - ay0) * (ax1 - ax0), area_b = (by1 - by0) * (bx1 - bx0);
    if (area_a <= 0 || area_b <= 0) return 0.0;
    const double inter =
        std::max(std::min(ay1, by1) - std::max(ay0, by0), 0.0) * std::max(std::min(ax1, bx1) - std::max(ax0, bx0), 0.0);
    return inter / (area_a + area_b - inter);
  };
  const std::size_t limit = std::min<std::size_t>(static_cast<std::size_t>(std::max(max_results, 0)), boxes.size());
  std::vector<std::size_t> kept;
  for (std::size_t c : candidates) {
    if (kept.size() >= limit) break;
    bool suppressed = false;
    for (auto it = kept.rbegin(); it != kept.rend() && !suppressed; ++it) suppressed = iou(c, *it) > iou_threshold;
    if (!suppressed) kept.push_back(c);
  }
  return kept;
}

SsdMobilenetV1 SsdMobilenetV1::load(const std::filesystem::path& model_dir) {
  return load_model<SsdMobilenetV1>(model_dir, kSsdManifest, "SSD MobileNet v1",
                                    [](const std::map<std::string, Tensor>& w) { return from_weights(w); });
}

SsdMobilenetV1 SsdMobilenetV1::from_weights(const std::map<std::string, Tensor>& weights) {
  auto need = [&](const std::string& name, const std::vector<int>& shape) -> const Tensor& {
    return require_weight(weights, name, shape);
  };
  auto conv = [&](const std::string& prefix, const std::string& bias_name, int kernel, int cin, int cout, int stride) {
    Conv c;
    c.weights = need(prefix + "/weights", {kernel, kernel, cin, cout});
    c.bias = need(prefix + "/" + bias_name, {cout});
    c.kernel = kernel;
    c.stride = stride;
    return c;
  };

  SsdMobilenetV1 net;
  net.conv0_ = conv("MobilenetV1/Conv2d_0_pointwise", "convolution_bn_offset", 3, 3, kBackboneChannels[0], 2);
  for (int i = 1; i <= 13; ++i) {
    const int cin = kBackboneChannels[i - 1], cout = kBackboneChannels[i];
    const std::string dw = "MobilenetV1/Conv2d_" + std::to_string(i) + "_depthwise";
    DepthwisePair& p = net.pairs_[i - 1];
    const Tensor& filter = need(dw + "/depthwise_weights", {3, 3, cin, 1});
    const Tensor& gamma = need(dw + "/BatchNorm/gamma", {cin});
    const Tensor& beta = need(dw + "/BatchNorm/beta", {cin});
    const Tensor& mean = need(dw + "/BatchNorm/moving_mean", {cin});
    const Tensor& variance = need(dw + "/BatchNorm/moving_variance", {cin});
    // Batch norm after a linear filter is a per-channel scale and shift: fold the scale into
    // the filter taps and keep the shift as a bias.
    p.depthwise.shape = {9 * cin};
    p.depthwise.values.resize(static_cast<std::size_t>(9) * cin);
    p.depthwise_bias.shape = {cin};
    p.depthwise_bias.values.resize(cin);
    for (int ch = 0; ch < cin; ++ch) {
      const double scale = gamma.values[ch] / std::sqrt(static_cast<double>(variance.values[ch]) + kBatchNormEpsilon);
      for (int tap = 0; tap < 9; ++tap)
        p.depthwise.values[tap * cin + ch] = static_cast<float>(filter.values[tap * cin + ch] * scale);
      p.depthwise_bias.values[ch] = static_cast<float>(beta.values[ch] - mean.values[ch] * scale);
    }
    p.stride = halves(i) ? 2 : 1;
    p.pointwise =
        conv("MobilenetV1/Conv2d_" + std::to_string(i) + "_pointwise", "convolution_bn_offset", 1, cin, cout, 1);
  }
  for (int i = 0; i < 8; ++i)
    net.extra_[i] = conv("Prediction/Conv2d_" + std::to_string(i) + "_pointwise", "convolution_bn_offset",
                         kExtra[i].kernel, kExtra[i].cin, kExtra[i].cout, i % 2 == 1 ? 2 : 1);
  for (int i = 0; i < 6; ++i) {
    const std::string prefix = "Prediction/BoxPredictor_" + std::to_string(i);
    BoxPredictor& b = net.predictors_[i];
    b.anchors_per_cell = kAnchorsPerCell[i];
    b.box = conv(prefix + "/BoxEncodingPredictor", "biases", 1, kPredictorChannels[i], 4 * b.anchors_per_cell, 1);
    b.cls = conv(prefix + "/ClassPredictor", "biases", 1, kPredictorChannels[i], 3 * b.anchors_per_cell, 1);
  }
  const Tensor& anchors = need("Output/extra_dim", {1, kSsdAnchorCount, 4});
  net.anchors_.resize(kSsdAnchorCount);
  for (int i = 0; i < kSsdAnchorCount; ++i)
    for (int k = 0; k < 4; ++k) net.anchors_[i][k] = anchors.values[static_cast<std::size_t>(i) * 4 + k];
  return net;
}

void SsdMobilenetV1::conv(const Conv& c, const Map& in, Map& out, bool relu6) {
  out.side = same_out(in.side, c.stride);
  out.channels = static_cast<int>(c.bias.values.size());
  const int pixels = out.side * out.side;
  out.values.resize(static_cast<std::size_t>(pixels) * out.channels);
  if (c.kernel == 3) {
    patches3x3(in.values.data(), in.side, in.side, in.channels, c.stride, patches_);
    matmul_bias(patches_.data(), pixels, 9 * in.channels, c.weights, c.bias, out.values.data());
  } else {
    // Every 1x1 convolution here has stride 1.
    matmul_bias(in.values.data(), pixels, in.channels, c.weights, c.bias, out.values.data());
  }
  if (relu6) {
    Eigen::Map<Eigen::ArrayXf> v(out.values.data(), static_cast<Eigen::Index>(out.values.size()));
    v = v.max(0.0f).min(6.0f);
  }
}

void SsdMobilenetV1::pair(const DepthwisePair& p, const Map& in, Map& out) {
  const int side = same_out(in.side, p.stride);
  const int pixels = side * side;
  depthwise_.resize(static_cast<std::size_t>(pixels) * in.channels);
  depthwise3x3(in.values.data(), in.side, in.side, in.channels, p.depthwise.values.data(), p.stride, depthwise_.data());
  {
    Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>> m(depthwise_.data(), in.channels, pixels);
    Eigen::Map<const Eigen::VectorXf> bias(p.depthwise_bias.values.data(), in.channels);
    m.colwise() += bias;
    m = m.array().max(0.0f).min(6.0f).matrix();
  }
  out.side = side;
  out.channels = static_cast<int>(p.pointwise.bias.values.size());
  out.values.resize(static_cast<std::size_t>(pixels) * out.channels);
  matmul_bias(depthwise_.data(), pixels, in.channels, p.pointwise.weights, p.pointwise.bias, out.values.data());
  Eigen::Map<Eigen::ArrayXf> v(out.values.data(), static_cast<Eigen::Index>(out.values.size()));
  v = v.max(0.0f).min(6.0f);
}

SsdMobilenetV1::Output SsdMobilenetV1::forward(const std::vector<float>& input) {
  if (anchors_.empty()) throw std::logic_error("SsdMobilenetV1: no weights loaded (use load or from_weights)");
  if (input.size() != static_cast<std::size_t>(kSsdInputSide) * kSsdInputSide * 3)
    throw std::invalid_argument("SsdMobilenetV1::forward: expected 512*512*3 values, got " +
                                std::to_string(input.size()));
  input_.values.assign(input.begin(), input.end());
  input_.side = kSsdInputSide;
  input_.channels = 3;
  Map &a = a_, &b = b_, &conv11 = conv11_;
  conv(conv0_, input_, a, true);
  for (int i = 1; i <= 13; ++i) {
    pair(pairs_[i - 1], a, b);
    std::swap(a, b);
    if (i == 11) conv11 = a;
  }
  // a: the backbone's 16x16x1024 output. The extra layers: 1x1 then 3x3 stride 2, four times;
  // the stride-2 outputs feed predictors 2..5.
  std::array<Map, 8>& extra = extra_maps_;
  conv(extra_[0], a, extra[0], true);
  for (int i = 1; i < 8; ++i) conv(extra_[i], extra[i - 1], extra[i], true);
  const std::array<const Map*, 6> sources = {&conv11, &a, &extra[1], &extra[3], &extra[5], &extra[7]};

  Output out;
  out.boxes.reserve(kSsdAnchorCount);
  out.scores.reserve(kSsdAnchorCount);
  for (int k = 0; k < 6; ++k) {
    const BoxPredictor& predictor = predictors_[k];
    const Map& source = *sources[k];
    Map &encodings = encodings_, &classes = classes_;
    conv(predictor.box, source, encodings, false);
    conv(predictor.cls, source, classes, false);
    const int cells = source.side * source.side, n = predictor.anchors_per_cell;
    for (int cell = 0; cell < cells; ++cell)
      for (int anchor = 0; anchor < n; ++anchor) {
        const std::size_t i = out.boxes.size();
        if (i >= anchors_.size()) throw std::logic_error("SsdMobilenetV1: more predictions than anchors");
        const float* e = &encodings.values[(static_cast<std::size_t>(cell) * n + anchor) * 4];
        const auto& p = anchors_[i];
        // face-api's decodeBoxesLayer, in float32 as tfjs computes it.
        const float height = p[2] - p[0], width = p[3] - p[1];
        const float cy = p[0] + height / 2, cx = p[1] + width / 2;
        const float half_h = std::exp(e[2] / 5) * height / 2, half_w = std::exp(e[3] / 5) * width / 2;
        const float y = e[0] / 10 * height + cy, xc = e[1] / 10 * width + cx;
        out.boxes.push_back({y - half_h, xc - half_w, y + half_h, xc + half_w});
        out.scores.push_back(sigmoid(classes.values[(static_cast<std::size_t>(cell) * n + anchor) * 3 + 1]));
      }
  }
  if (out.boxes.size() != anchors_.size())
    throw std::logic_error("SsdMobilenetV1: " + std::to_string(out.boxes.size()) + " predictions for " +
                           std::to_string(anchors_.size()) + " anchors");
  return out;
}

std::vector<SsdDetection> SsdMobilenetV1::detect(const RgbImage& image, const SsdOptions& options) {
  if (!(options.min_confidence > 0 && options.min_confidence < 1))
    throw std::invalid_argument("SSD min_confidence must be between 0 and 1 (exclusive), got " +
                                std::to_string(options.min_confidence));
  if (options.max_results < 1)
    throw std::invalid_argument("SSD max_results must be at least 1, got " + std::to_string(options.max_results));
  const Output raw = forward(ssd_preprocess(image));
  const auto kept =
      ssd_non_max_suppression(raw.boxes, raw.scores, options.max_results, kSsdIouThreshold, options.min_confidence);
  // The boxes are relative to the padded square; face-api scales them back by the square's
  // side over the image's reshaped side (computeReshapedDimensions rounds it), then by the
  // image's size.
  const double longest = std::max(image.width, image.height);
  const double pad_x = kSsdInputSide / std::round(image.width * kSsdInputSide / longest);
  const double pad_y = kSsdInputSide / std::round(image.height * kSsdInputSide / longest);
  std::vector<SsdDetection> faces;
  faces.reserve(kept.size());
  for (std::size_t i : kept) {
    const auto& b = raw.boxes[i];
    const double top = std::max(0.0f, b[0]) * pad_y, bottom = std::min(1.0f, b[2]) * pad_y;
    const double left = std::max(0.0f, b[1]) * pad_x, right = std::min(1.0f, b[3]) * pad_x;
    SsdDetection d;
    d.x = left * image.width;
    d.y = top * image.height;
    d.width = (right - left) * image.width;
    d.height = (bottom - top) * image.height;
    d.score = raw.scores[i];
    faces.push_back(d);
  }
  return faces;
}

}  // namespace vita::face_net
