// The face expression network of face-api (FaceExpressionNet), run in C++ on Eigen.
//
// Loads the trained weights that the npm package @vladmandic/face-api ships
// (model/face_expression_model-weights_manifest.json and the shard it names) and reproduces
// face-api's forward pass: an RGB face crop is zero-padded to a square, resized to 112x112
// (TensorFlow.js bilinear), mean-subtracted and divided by 255, then four dense blocks of
// separable convolutions, a global mean, a 256x7 fully connected layer and a softmax give the
// probabilities of the seven expressions below. docs: the plugin's README.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vita::face_net {

// The label order of face-api's FACE_EXPRESSION_LABELS, which is the order of the outputs.
inline constexpr std::array<std::string_view, 7> kExpressionLabels = {"neutral", "happy",     "sad",      "angry",
                                                                      "fearful", "disgusted", "surprised"};
using Expressions = std::array<double, 7>;

inline constexpr int kInputSide = 112;
inline constexpr int kFeatureCount = 256;

// A model file that cannot be read or does not describe this network. The message names the
// file, the weight entry and the value at fault.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One decoded weight tensor: the shape from the manifest and float32 values, row-major in
// TensorFlow's layout (convolution filters HWIO, depthwise filters [H, W, C, 1]).
struct Tensor {
  std::vector<int> shape;
  std::vector<float> values;
};

// Decodes a tfjs weights manifest (a JSON array of groups {paths, weights}) and the shard files
// it names, which sit in the manifest's directory. Each group's shards are concatenated and its
// entries are read from that in order: float32 little-endian, or quantised as uint8/uint16
// (value = q * scale + min, tf.io.decodeWeights' rule) or float16. Throws ModelError.
std::map<std::string, Tensor> load_weights_manifest(const std::filesystem::path& manifest_file);

// The entry `name` of decoded weights, checked to have `shape`; throws ModelError naming the
// entry and both shapes (or that it is missing).
const Tensor& require_weight(const std::map<std::string, Tensor>& weights, const std::string& name,
                             const std::vector<int>& shape);

// A network read from `model_dir`/`manifest_name` by `build` (its from_weights): a missing
// manifest is reported as such ("model_dir should hold face-api's <what> model"), and every
// ModelError is prefixed with the manifest's path.
template <typename Net, typename Build>
Net load_model(const std::filesystem::path& model_dir, const std::string& manifest_name, const std::string& what,
               Build build) {
  const std::filesystem::path manifest = model_dir / manifest_name;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(manifest, ec))
    throw ModelError(manifest.string() + ": not found (model_dir should hold face-api's " + what + " model)");
  try {
    return build(load_weights_manifest(manifest));
  } catch (const ModelError& e) {
    const std::string message = e.what();
    if (message.rfind(manifest.string(), 0) == 0) throw;
    throw ModelError(manifest.string() + ": " + message);
  }
}

// An RGB image of floats in 0..255, rows top to bottom, pixels interleaved R, G, B.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<float> pixels;  // width * height * 3
};

// The network's input: face-api's padToSquare (zeros, centred, the odd pixel after) and, when
// the side is not 112, tf.image.resizeBilinear (align_corners and half_pixel_centers false),
// then (x - channel mean) / 255. Returns 112 * 112 * 3 floats, HWC.
std::vector<float> preprocess(const RgbImage& crop);

class ExpressionNet {
 public:
  ExpressionNet() = default;
  // The layers point into the weight map, whose nodes a move keeps and a copy would not.
  ExpressionNet(const ExpressionNet&) = delete;
  ExpressionNet& operator=(const ExpressionNet&) = delete;
  ExpressionNet(ExpressionNet&&) = default;
  ExpressionNet& operator=(ExpressionNet&&) = default;

  // Reads face_expression_model-weights_manifest.json (and its shard) from `model_dir`.
  static ExpressionNet load(const std::filesystem::path& model_dir);
  // From already decoded weights (tests perturb them through this); checks every name and
  // shape the forward pass needs.
  static ExpressionNet from_weights(std::map<std::string, Tensor> weights);

  // The seven probabilities for a face crop of any size (at least 1x1).
  Expressions predict(const RgbImage& crop);
  // The same from a preprocessed 112x112x3 input; `features`, when not null, receives the
  // 256 pooled features that feed the classifier.
  Expressions predict_input(const std::vector<float>& input, std::vector<float>* features = nullptr);

  // Not thread-safe: one instance keeps its scratch buffers between calls (one per node).
 private:
  struct SeparableConv {
    const Tensor* depthwise = nullptr;  // [3, 3, Cin, 1]
    const Tensor* pointwise = nullptr;  // [1, 1, Cin, Cout]
    const Tensor* bias = nullptr;       // [Cout]
  };
  struct DenseBlock {
    int in_channels = 0, out_channels = 0;
    const Tensor* first_filters = nullptr;  // dense0 only: regular conv [3, 3, 3, 32]
    const Tensor* first_bias = nullptr;
    SeparableConv first;                // dense1..3: separable conv with stride 2
    std::array<SeparableConv, 3> rest;  // conv1..conv3, stride 1
  };

  std::map<std::string, Tensor> weights_;
  std::array<DenseBlock, 4> blocks_;
  const Tensor* fc_weights_ = nullptr;  // [256, 7], row = input feature
  const Tensor* fc_bias_ = nullptr;     // [7]

  // Scratch: the block's input and its four outputs, plus the relu'd sums fed to conv2/conv3.
  std::vector<float> x_, out1_, out2_, out3_, out4_, sum_, depthwise_;
};

}  // namespace vita::face_net
