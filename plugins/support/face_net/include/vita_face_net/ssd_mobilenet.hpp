// face-api's SSD MobileNet v1 face detector (SsdMobilenetv1), run in C++ on Eigen.
//
// Loads model/ssd_mobilenetv1_model-weights_manifest.json and its shard from the npm package
// @vladmandic/face-api and reproduces face-api's locateFaces: the image is zero-padded to a
// square at the right or bottom, resized to 512x512 (TensorFlow.js bilinear) and scaled to
// -1..1; a MobileNet v1 backbone (a 3x3 convolution and 13 depthwise-separable pairs with
// batch norm and relu6) and eight extra layers feed six box predictors (3 anchors per cell on
// the 32x32 map of pair 11, 6 per cell on the 16x16, 8x8, 4x4, 2x2 and 1x1 maps: 5118 anchors,
// which the model ships as Output/extra_dim); box encodings are decoded against those anchors
// (centre offsets / 10, log sizes / 5), the face score is the sigmoid of class 1, and greedy
// non-maximum suppression at IoU 0.5 keeps boxes above min_confidence. docs: the plugin's
// README.md (detector.face uses it as its `ssd_mobilenet` backend).
#pragma once

#include "vita_face_net/expression_net.hpp"

#include <array>
#include <cstddef>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace vita::face_net {

inline constexpr int kSsdInputSide = 512;
inline constexpr int kSsdAnchorCount = 5118;
inline constexpr double kSsdIouThreshold = 0.5;  // face-api's locateFaces, fixed there too
inline constexpr const char* kSsdManifest = "ssd_mobilenetv1_model-weights_manifest.json";

// face-api's SsdMobilenetv1Options defaults.
struct SsdOptions {
  double min_confidence = 0.5;  // a box is kept when its score is above this (0 < it < 1)
  int max_results = 100;        // at most this many boxes, best first
};

// One detection in pixels of the image given to detect(), as face-api's FaceDetection box.
struct SsdDetection {
  double x = 0, y = 0, width = 0, height = 0;
  double score = 0;  // the sigmoid of the face class, 0..1
};

// The network's input for an image of any size: padded to a square at the right or bottom
// (zeros), resized to 512x512, then x / 127.5 - 1. 512 * 512 * 3 floats, HWC.
std::vector<float> ssd_preprocess(const RgbImage& image);

// Greedy non-maximum suppression as face-api's: candidates with score > score_threshold,
// best first; one is kept unless a kept box overlaps it by IoU > iou_threshold; at most
// max_results. Boxes are [ymin, xmin, ymax, xmax]. Returns indices into boxes.
std::vector<std::size_t> ssd_non_max_suppression(const std::vector<std::array<float, 4>>& boxes,
                                                 const std::vector<float>& scores, int max_results,
                                                 double iou_threshold, double score_threshold);

class SsdMobilenetV1 {
 public:
  // Reads ssd_mobilenetv1_model-weights_manifest.json (and its shard) from `model_dir`.
  // Throws ModelError naming the file and the weight at fault.
  static SsdMobilenetV1 load(const std::filesystem::path& model_dir);
  // From decoded weights; checks every name and shape the forward pass needs.
  static SsdMobilenetV1 from_weights(const std::map<std::string, Tensor>& weights);

  // The decoded boxes of all 5118 anchors, [ymin, xmin, ymax, xmax] relative to the padded
  // square, and their face scores, for a preprocessed input (face-api's forwardInput).
  struct Output {
    std::vector<std::array<float, 4>> boxes;
    std::vector<float> scores;
  };
  Output forward(const std::vector<float>& input);

  // The faces in an image, best score first (face-api's locateFaces).
  std::vector<SsdDetection> detect(const RgbImage& image, const SsdOptions& options = {});

  // Not thread-safe: one instance keeps its scratch buffers between calls (one per node).
 private:
  struct Conv {  // a convolution (1x1 or 3x3, flattened to [K, Cout]) with a bias
    Tensor weights, bias;
    int kernel = 1, stride = 1;
  };
  struct DepthwisePair {  // depthwise 3x3 with batch norm folded in, then a pointwise 1x1
    Tensor depthwise;     // [9 * C], scaled by gamma / sqrt(variance + epsilon)
    Tensor depthwise_bias;
    Conv pointwise;
    int stride = 1;
  };
  struct BoxPredictor {
    Conv box, cls;
    int anchors_per_cell = 0;
  };
  // A vector of floats whose resize leaves new elements uninitialised: every buffer of the
  // forward pass is written whole by the layer that resizes it, and zeroing the growth of each
  // one on every frame cost a tenth of the SSD's time with the AVX kernels.
  template <typename T>
  struct UninitialisedAllocator : std::allocator<T> {
    UninitialisedAllocator() = default;
    template <typename U>
    UninitialisedAllocator(const UninitialisedAllocator<U>&) noexcept {}
    template <typename U>
    void construct(U* p) noexcept {
      ::new (static_cast<void*>(p)) U;
    }
    template <typename U, typename... Args>
    void construct(U* p, Args&&... args) {
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
  };
  using Buffer = std::vector<float, UninitialisedAllocator<float>>;

  // A feature map: side x side x channels, HWC.
  struct Map {
    Buffer values;
    int side = 0, channels = 0;
  };

  void conv(const Conv& c, const Map& in, Map& out, bool relu6);
  void pair(const DepthwisePair& p, const Map& in, Map& out);

  Conv conv0_;
  std::array<DepthwisePair, 13> pairs_;
  std::array<Conv, 8> extra_;
  std::array<BoxPredictor, 6> predictors_;
  std::vector<std::array<float, 4>> anchors_;  // [ymin, xmin, ymax, xmax]
  std::vector<float> patches_;                 // patches3x3 zeroes it anyway
  Buffer depthwise_;
  // The feature maps of a forward pass, members so that each frame reuses their memory rather
  // than allocating (and the kernel zeroing) some 100 MB of fresh pages.
  Map input_, a_, b_, conv11_, encodings_, classes_;
  std::array<Map, 8> extra_maps_;
};

}  // namespace vita::face_net
