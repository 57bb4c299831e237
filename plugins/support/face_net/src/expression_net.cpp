#include "vita_face_net/expression_net.hpp"

#include "vita_face_net/conv_ops.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>

namespace vita::face_net {

namespace fs = std::filesystem;

namespace {

std::vector<unsigned char> read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ModelError(file.string() + ": cannot open");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// IEEE 754 binary16 to float (tfjs's float16 quantisation stores weights this way).
float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const int exponent = (h >> 10) & 0x1f;
  std::uint32_t mantissa = h & 0x3ffu;
  std::uint32_t bits = 0;
  if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | (mantissa << 13);
  } else if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: normalise it
      int e = -1;
      do {
        ++e;
        mantissa <<= 1;
      } while ((mantissa & 0x400u) == 0);
      bits = sign | static_cast<std::uint32_t>(127 - 15 - e) << 23 | (mantissa & 0x3ffu) << 13;
    }
  } else {
    bits = sign | static_cast<std::uint32_t>(exponent - 15 + 127) << 23 | mantissa << 13;
  }
  return std::bit_cast<float>(bits);
}

template <typename T>
T read_le(const unsigned char* p) {
  T value{};
  std::memcpy(&value, p, sizeof(T));  // the shards are little-endian, as is every target VITA builds for
  return value;
}

// The decoded values of one manifest entry starting at `bytes`.
std::vector<float> decode_entry(const std::string& where, const std::string& dtype, const nlohmann::json* quant,
                                const unsigned char* bytes, std::size_t count) {
  std::vector<float> values(count);
  if (quant) {
    const std::string qtype = quant->value("dtype", "");
    if (qtype == "float16") {
      for (std::size_t i = 0; i < count; ++i) values[i] = half_to_float(read_le<std::uint16_t>(bytes + 2 * i));
      return values;
    }
    if (qtype != "uint8" && qtype != "uint16")
      throw ModelError(where + ": quantization.dtype \"" + qtype + "\" is not uint8, uint16 or float16");
    if (!quant->contains("scale") || !(*quant)["scale"].is_number() || !quant->contains("min") ||
        !(*quant)["min"].is_number())
      throw ModelError(where + ": quantization " + quant->dump() + " needs numeric scale and min");
    const double scale = (*quant)["scale"].get<double>();
    const double min = (*quant)["min"].get<double>();
    for (std::size_t i = 0; i < count; ++i) {
      const double q = qtype == "uint8" ? bytes[i] : read_le<std::uint16_t>(bytes + 2 * i);
      values[i] = static_cast<float>(q * scale + min);
    }
    return values;
  }
  if (dtype == "float32") {
    for (std::size_t i = 0; i < count; ++i) values[i] = read_le<float>(bytes + 4 * i);
  } else if (dtype == "int32") {
    for (std::size_t i = 0; i < count; ++i) values[i] = static_cast<float>(read_le<std::int32_t>(bytes + 4 * i));
  } else {
    throw ModelError(where + ": dtype \"" + dtype + "\" is not float32 or int32");
  }
  return values;
}

std::size_t bytes_per_value(const nlohmann::json* quant) {
  if (!quant) return 4;
  return quant->value("dtype", "") == "uint8" ? 1 : 2;
}

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace

std::map<std::string, Tensor> load_weights_manifest(const fs::path& manifest_file) {
  const auto text = read_file(manifest_file);
  nlohmann::json manifest;
  try {
    manifest = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw ModelError(manifest_file.string() + ": not JSON: " + e.what());
  }
  if (!manifest.is_array())
    throw ModelError(manifest_file.string() + ": expected a JSON array of weight groups, got " +
                     std::string(manifest.type_name()));
  std::map<std::string, Tensor> tensors;
  for (std::size_t g = 0; g < manifest.size(); ++g) {
    const auto& group = manifest[g];
    const std::string where_group = manifest_file.string() + ": group " + std::to_string(g);
    if (!group.is_object() || !group.contains("paths") || !group["paths"].is_array() || !group.contains("weights") ||
        !group["weights"].is_array())
      throw ModelError(where_group + ": needs arrays \"paths\" and \"weights\"");
    std::vector<unsigned char> buffer;
    for (const auto& p : group["paths"]) {
      if (!p.is_string()) throw ModelError(where_group + ": paths: " + p.dump() + " is not a string");
      const auto shard = read_file(manifest_file.parent_path() / p.get<std::string>());
      buffer.insert(buffer.end(), shard.begin(), shard.end());
    }
    std::size_t offset = 0;
    for (const auto& entry : group["weights"]) {
      if (!entry.is_object() || !entry.contains("name") || !entry["name"].is_string())
        throw ModelError(where_group + ": weight entry " + entry.dump() + " has no string \"name\"");
      const std::string name = entry["name"].get<std::string>();
      const std::string where = manifest_file.string() + ": weight '" + name + "'";
      if (!entry.contains("shape") || !entry["shape"].is_array()) throw ModelError(where + ": no \"shape\" array");
      Tensor t;
      std::size_t count = 1;
      for (const auto& d : entry["shape"]) {
        if (!d.is_number_integer() || d.get<long long>() < 0)
          throw ModelError(where + ": shape " + entry["shape"].dump() + " has a non-integer or negative size");
        t.shape.push_back(d.get<int>());
        count *= static_cast<std::size_t>(d.get<long long>());
      }
      const std::string dtype = entry.value("dtype", "float32");
      const nlohmann::json* quant = entry.contains("quantization") ? &entry["quantization"] : nullptr;
      if (quant && !quant->is_object())
        throw ModelError(where + ": quantization " + quant->dump() + " is not an object");
      const std::size_t size = count * bytes_per_value(quant);
      if (offset + size > buffer.size())
        throw ModelError(where + ": needs bytes " + std::to_string(offset) + ".." + std::to_string(offset + size) +
                         " but the shards " + group["paths"].dump() + " hold " + std::to_string(buffer.size()));
      t.values = decode_entry(where, dtype, quant, buffer.data() + offset, count);
      offset += size;
      if (!tensors.emplace(name, std::move(t)).second) throw ModelError(where + ": listed twice");
    }
    if (offset != buffer.size())
      throw ModelError(where_group + ": the shards " + group["paths"].dump() + " hold " +
                       std::to_string(buffer.size()) + " bytes but the entries describe " + std::to_string(offset));
  }
  return tensors;
}

std::vector<float> preprocess(const RgbImage& crop) {
  if (crop.width <= 0 || crop.height <= 0 ||
      crop.pixels.size() != static_cast<std::size_t>(crop.width) * crop.height * 3)
    throw std::invalid_argument("preprocess: a " + std::to_string(crop.width) + "x" + std::to_string(crop.height) +
                                " crop needs width*height*3 pixel values, got " + std::to_string(crop.pixels.size()));
  static constexpr std::array<float, 3> kMean = {122.782f, 117.001f, 104.298f};
  std::vector<float> input = square_resize(crop, kInputSide, /*centre=*/true);
  for (std::size_t i = 0; i < input.size(); ++i) input[i] = (input[i] - kMean[i % 3]) / 255.0f;
  return input;
}

const Tensor& require_weight(const std::map<std::string, Tensor>& weights, const std::string& name,
                             const std::vector<int>& shape) {
  auto it = weights.find(name);
  if (it == weights.end()) throw ModelError("weight '" + name + "' is missing");
  if (it->second.shape != shape) {
    auto str = [](const std::vector<int>& s) {
      std::string out = "[";
      for (std::size_t i = 0; i < s.size(); ++i) out += (i ? "," : "") + std::to_string(s[i]);
      return out + "]";
    };
    throw ModelError("weight '" + name + "' has shape " + str(it->second.shape) + ", expected " + str(shape));
  }
  return it->second;
}

ExpressionNet ExpressionNet::load(const fs::path& model_dir) {
  return load_model<ExpressionNet>(model_dir, "face_expression_model-weights_manifest.json", "face expression",
                                   [](std::map<std::string, Tensor> w) { return from_weights(std::move(w)); });
}

ExpressionNet ExpressionNet::from_weights(std::map<std::string, Tensor> weights) {
  ExpressionNet net;
  net.weights_ = std::move(weights);
  auto need = [&](const std::string& name, const std::vector<int>& shape) {
    return &require_weight(net.weights_, name, shape);
  };
  static constexpr std::array<int, 5> kChannels = {3, 32, 64, 128, 256};
  for (int b = 0; b < 4; ++b) {
    DenseBlock& block = net.blocks_[b];
    block.in_channels = kChannels[b];
    block.out_channels = kChannels[b + 1];
    const std::string prefix = "dense" + std::to_string(b) + "/conv";
    auto separable = [&](int conv, int cin, int cout) {
      const std::string p = prefix + std::to_string(conv);
      return SeparableConv{need(p + "/depthwise_filter", {3, 3, cin, 1}),
                           need(p + "/pointwise_filter", {1, 1, cin, cout}), need(p + "/bias", {cout})};
    };
    if (b == 0) {
      block.first_filters = need(prefix + "0/filters", {3, 3, 3, block.out_channels});
      block.first_bias = need(prefix + "0/bias", {block.out_channels});
    } else {
      block.first = separable(0, block.in_channels, block.out_channels);
    }
    for (int conv = 1; conv <= 3; ++conv)
      block.rest[conv - 1] = separable(conv, block.out_channels, block.out_channels);
  }
  net.fc_weights_ = need("fc/weights", {kFeatureCount, static_cast<int>(kExpressionLabels.size())});
  net.fc_bias_ = need("fc/bias", {static_cast<int>(kExpressionLabels.size())});
  return net;
}

Expressions ExpressionNet::predict(const RgbImage& crop) { return predict_input(preprocess(crop)); }

Expressions ExpressionNet::predict_input(const std::vector<float>& input, std::vector<float>* features) {
  if (!fc_weights_) throw std::logic_error("ExpressionNet: no weights loaded (use load or from_weights)");
  if (input.size() != static_cast<std::size_t>(kInputSide) * kInputSide * 3)
    throw std::invalid_argument("predict_input: expected 112*112*3 values, got " + std::to_string(input.size()));
  int side = kInputSide;
  x_ = input;
  for (const DenseBlock& block : blocks_) {
    const int out_side = same_out(side, 2);
    const int pixels = out_side * out_side;
    const std::size_t n = static_cast<std::size_t>(pixels) * block.out_channels;
    for (auto* v : {&out1_, &out2_, &out3_, &out4_, &sum_}) v->resize(n);
    // Element-wise work through Eigen arrays, so it is vectorised whatever the optimisation level.
    const auto size = static_cast<Eigen::Index>(n);
    auto array = [size](std::vector<float>& v) { return Eigen::Map<Eigen::ArrayXf>(v.data(), size); };

    // out1 = relu(conv0(x, stride 2)): a regular 3x3 convolution in the first block (as a
    // matrix product of 3x3x3 patches), a separable one in the others.
    if (block.first_filters) {
      patches3x3(x_.data(), side, side, 3, 2, depthwise_);
      matmul_bias(depthwise_.data(), pixels, 27, *block.first_filters, *block.first_bias, out1_.data());
    } else {
      depthwise_.resize(static_cast<std::size_t>(pixels) * block.in_channels);
      depthwise3x3(x_.data(), side, side, block.in_channels, block.first.depthwise->values.data(), 2,
                   depthwise_.data());
      matmul_bias(depthwise_.data(), pixels, block.in_channels, *block.first.pointwise, *block.first.bias,
                  out1_.data());
    }
    array(out1_) = array(out1_).max(0.0f);

    const int c = block.out_channels;
    depthwise_.resize(n);
    auto separable = [&](const SeparableConv& conv, const std::vector<float>& in, std::vector<float>& out) {
      depthwise3x3(in.data(), out_side, out_side, c, conv.depthwise->values.data(), 1, depthwise_.data());
      matmul_bias(depthwise_.data(), pixels, c, *conv.pointwise, *conv.bias, out.data());
    };
    separable(block.rest[0], out1_, out2_);  // out2 = conv1(out1), no relu of its own
    array(sum_) = (array(out1_) + array(out2_)).max(0.0f);
    separable(block.rest[1], sum_, out3_);
    array(sum_) = (array(out1_) + array(out2_) + array(out3_)).max(0.0f);
    separable(block.rest[2], sum_, out4_);
    x_.resize(n);
    array(x_) = (array(out1_) + array(out2_) + array(out3_) + array(out4_)).max(0.0f);
    side = out_side;
  }

  // avgPool 7x7, stride 2, 'valid' on 7x7x256 is the mean over the 49 positions.
  const int pixels = side * side;
  Eigen::Map<const RowMatrix> final_map(x_.data(), pixels, kFeatureCount);
  const Eigen::RowVectorXf pooled = final_map.colwise().sum() / static_cast<float>(pixels);
  if (features) features->assign(pooled.data(), pooled.data() + kFeatureCount);

  const int classes = static_cast<int>(kExpressionLabels.size());
  Eigen::Map<const RowMatrix> w(fc_weights_->values.data(), kFeatureCount, classes);
  Eigen::Map<const Eigen::RowVectorXf> b(fc_bias_->values.data(), classes);
  const Eigen::RowVectorXf logits = pooled * w + b;
  const float top = logits.maxCoeff();
  Expressions p{};
  double total = 0;
  for (int k = 0; k < classes; ++k) total += p[k] = std::exp(static_cast<double>(logits[k] - top));
  for (double& v : p) v /= total;
  return p;
}

}  // namespace vita::face_net
