// face-api's tiny face detector (TinyFaceDetector, a TinyYolov2 with separable convolutions),
// run in C++ on Eigen.
//
// Loads model/tiny_face_detector_model-weights_manifest.json and its shard from the npm package
// @vladmandic/face-api and reproduces face-api's TinyYolov2Base.detect: the image is zero-padded
// to a square at the right or bottom, resized to input_size x input_size (TensorFlow.js
// bilinear; any multiple of 32), the channel means (117.001, 114.697, 97.404) subtracted and
// divided by 255; a 3x3 'valid' convolution (3 -> 16), then five depthwise-separable 3x3
// convolutions (16 -> 32 -> 64 -> 128 -> 256 -> 512), each layer followed by leaky ReLU (0.1)
// and a 2x2 max-pool (stride 2 after the first five, stride 1 after the last), and a 1x1
// convolution to 5 anchors x (x, y, w, h, score) per cell of a (input_size / 32)-ish grid.
// A cell's box is (col + sigmoid(x), row + sigmoid(y)) / cells for the centre and
// exp(w or h) * anchor / cells for the size; its score is sigmoid(score); boxes above the score
// threshold go through greedy non-maximum suppression at IoU 0.4. docs: the plugin's README.md
// (detector.face uses it as its `tiny_face` backend).
#pragma once

#include "vita_face_net/expression_net.hpp"

#include <array>
#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace vita::face_net {

inline constexpr const char* kTinyFaceManifest = "tiny_face_detector_model-weights_manifest.json";
inline constexpr double kTinyFaceIouThreshold = 0.4;  // face-api's IOU_THRESHOLD, fixed there too
inline constexpr int kTinyFaceAnchors = 5;
inline constexpr int kTinyFaceBoxEncoding = 5;  // x, y, w, h, score (one class: no class scores)

// face-api's TinyFaceDetectorOptions defaults.
struct TinyFaceOptions {
  int input_size = 416;          // the network's input side; a multiple of 32, at least 32
  double score_threshold = 0.5;  // a box is kept when its score is above this (0 < it < 1)
};

// One detection in pixels of the image given to detect(), as face-api's FaceDetection box (not
// clipped to the image: a face at the edge may reach past it).
struct TinyFaceDetection {
  double x = 0, y = 0, width = 0, height = 0;
  double score = 0;  // sigmoid of the box's score output, 0..1
};

// The network's input for an image of any size: padded to a square at the right or bottom
// (zeros), resized to input_size x input_size, then (x - channel mean) / 255. HWC floats.
std::vector<float> tiny_face_preprocess(const RgbImage& image, int input_size);

// The side of the output grid for an input side: the 'valid' first convolution takes 2, then
// five max-pools halve it (rounding up). 416 -> 13, 512 -> 16, 320 -> 10.
int tiny_face_cells(int input_size);

class TinyFaceDetector {
 public:
  // Reads tiny_face_detector_model-weights_manifest.json (and its shard) from `model_dir`.
  // Throws ModelError naming the file and the weight at fault.
  static TinyFaceDetector load(const std::filesystem::path& model_dir);
  // From decoded weights; checks every name and shape the forward pass needs.
  static TinyFaceDetector from_weights(const std::map<std::string, Tensor>& weights);

  // The raw output for a preprocessed input of input_size x input_size x 3 (face-api's
  // forwardInput): cells x cells x (5 anchors x 5), row-major HWC.
  struct Output {
    std::vector<float> grid;
    int cells = 0;
  };
  Output forward(const std::vector<float>& input, int input_size);

  // The faces in an image, best score first (face-api's locateFaces). Throws
  // std::invalid_argument naming a bad input_size or score_threshold.
  std::vector<TinyFaceDetection> detect(const RgbImage& image, const TinyFaceOptions& options = {});

  // Not thread-safe: one instance keeps its scratch buffers between calls (one per node).
 private:
  struct SeparableConv {  // depthwise 3x3 (no bias), pointwise 1x1, then the bias
    Tensor depthwise;     // [9 * Cin]
    Tensor pointwise;     // [Cin, Cout]
    Tensor bias;          // [Cout]
  };

  Tensor conv0_weights_, conv0_bias_;  // [27, 16] (a 3x3x3x16 filter flattened), [16]
  std::array<SeparableConv, 5> separable_;
  Tensor conv8_weights_, conv8_bias_;  // [512, 25], [25]
  std::vector<float> a_, b_, depthwise_;
};

}  // namespace vita::face_net
