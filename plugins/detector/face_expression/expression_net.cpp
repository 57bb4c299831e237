#include "vita_face/expression_net.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>

namespace vita_face {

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

// TensorFlow's 'same' padding: how many zero rows (or columns) go before the input.
int same_pad_before(int in, int out, int stride, int kernel) {
  const int total = std::max((out - 1) * stride + kernel - in, 0);
  return total / 2;
}

int same_out(int in, int stride) { return (in + stride - 1) / stride; }

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// 3x3 depthwise convolution (multiplier 1), HWC layout, 'same' padding.
void depthwise3x3(const float* in, int h, int w, int c, const float* filter, int stride, float* out) {
  const int oh = same_out(h, stride), ow = same_out(w, stride);
  const int pad_y = same_pad_before(h, oh, stride, 3), pad_x = same_pad_before(w, ow, stride, 3);
  std::fill(out, out + static_cast<std::size_t>(oh) * ow * c, 0.0f);
  for (int oy = 0; oy < oh; ++oy) {
    for (int ox = 0; ox < ow; ++ox) {
      float* o = out + (static_cast<std::size_t>(oy) * ow + ox) * c;
      for (int ky = 0; ky < 3; ++ky) {
        const int iy = oy * stride + ky - pad_y;
        if (iy < 0 || iy >= h) continue;
        for (int kx = 0; kx < 3; ++kx) {
          const int ix = ox * stride + kx - pad_x;
          if (ix < 0 || ix >= w) continue;
          // An Eigen array, so the channel loop is vectorised whatever the optimisation level.
          Eigen::Map<Eigen::ArrayXf> acc(o, c);
          acc += Eigen::Map<const Eigen::ArrayXf>(in + (static_cast<std::size_t>(iy) * w + ix) * c, c) *
                 Eigen::Map<const Eigen::ArrayXf>(filter + (ky * 3 + kx) * c, c);
        }
      }
    }
  }
}

// out (pixels x Cout) = in (pixels x Cin) * W (Cin x Cout) + bias.
void matmul_bias(const float* in, int pixels, int cin, const Tensor& weights, const Tensor& bias, float* out) {
  const int cout = static_cast<int>(bias.values.size());
  Eigen::Map<const RowMatrix> a(in, pixels, cin);
  Eigen::Map<const RowMatrix> b(weights.values.data(), cin, cout);
  Eigen::Map<const Eigen::RowVectorXf> bv(bias.values.data(), cout);
  Eigen::Map<RowMatrix> o(out, pixels, cout);
  o.noalias() = a * b;
  o.rowwise() += bv;
}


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
      if (!entry.contains("shape") || !entry["shape"].is_array())
        throw ModelError(where + ": no \"shape\" array");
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
      if (quant && !quant->is_object()) throw ModelError(where + ": quantization " + quant->dump() + " is not an object");
      const std::size_t size = count * bytes_per_value(quant);
      if (offset + size > buffer.size())
        throw ModelError(where + ": needs bytes " + std::to_string(offset) + ".." + std::to_string(offset + size) +
                         " but the shards " + group["paths"].dump() + " hold " + std::to_string(buffer.size()));
      t.values = decode_entry(where, dtype, quant, buffer.data() + offset, count);
      offset += size;
      if (!tensors.emplace(name, std::move(t)).second) throw ModelError(where + ": listed twice");
    }
    if (offset != buffer.size())
      throw ModelError(where_group + ": the shards " + group["paths"].dump() + " hold " + std::to_string(buffer.size()) +
                       " bytes but the entries describe " + std::to_string(offset));
  }
  return tensors;
}

std::vector<float> preprocess(const RgbImage& crop) {
  if (crop.width <= 0 || crop.height <= 0 ||
      crop.pixels.size() != static_cast<std::size_t>(crop.width) * crop.height * 3)
    throw std::invalid_argument("preprocess: a " + std::to_string(crop.width) + "x" + std::to_string(crop.height) +
                                " crop needs width*height*3 pixel values, got " + std::to_string(crop.pixels.size()));
  // Pad to a square: the short side gets d zero rows or columns, Math.round(d / 2) after the
  // image and the rest before it.
  const int side = std::max(crop.width, crop.height);
  const int d = std::abs(crop.width - crop.height);
  const int before = d - (d + 1) / 2;
  const int x0 = crop.width < crop.height ? before : 0;
  const int y0 = crop.height < crop.width ? before : 0;
  auto padded = [&](int y, int x, int c) -> float {
    const int sx = x - x0, sy = y - y0;
    if (sx < 0 || sy < 0 || sx >= crop.width || sy >= crop.height) return 0.0f;
    return crop.pixels[(static_cast<std::size_t>(sy) * crop.width + sx) * 3 + c];
  };

  static constexpr std::array<float, 3> kMean = {122.782f, 117.001f, 104.298f};
  std::vector<float> input(static_cast<std::size_t>(kInputSide) * kInputSide * 3);
  // tf.image.resizeBilinear without align_corners or half-pixel centres: source = dst * ratio,
  // interpolated horizontally first, in double precision as the JS kernel does.
  const double ratio = static_cast<double>(side) / kInputSide;
  for (int r = 0; r < kInputSide; ++r) {
    const double sy = ratio * r;
    const int y_lo = std::max(0, static_cast<int>(std::floor(sy)));
    const int y_hi = std::min(side - 1, static_cast<int>(std::ceil(sy)));
    const double fy = sy - y_lo;
    for (int col = 0; col < kInputSide; ++col) {
      const double sx = ratio * col;
      const int x_lo = std::max(0, static_cast<int>(std::floor(sx)));
      const int x_hi = std::min(side - 1, static_cast<int>(std::ceil(sx)));
      const double fx = sx - x_lo;
      for (int c = 0; c < 3; ++c) {
        const double top_left = padded(y_lo, x_lo, c), top_right = padded(y_lo, x_hi, c);
        const double bottom_left = padded(y_hi, x_lo, c), bottom_right = padded(y_hi, x_hi, c);
        const double top = top_left + (top_right - top_left) * fx;
        const double bottom = bottom_left + (bottom_right - bottom_left) * fx;
        const float value = static_cast<float>(top + (bottom - top) * fy);
        input[(static_cast<std::size_t>(r) * kInputSide + col) * 3 + c] = (value - kMean[c]) / 255.0f;
      }
    }
  }
  return input;
}

ExpressionNet ExpressionNet::load(const fs::path& model_dir) {
  const fs::path manifest = model_dir / "face_expression_model-weights_manifest.json";
  std::error_code ec;
  if (!fs::is_regular_file(manifest, ec))
    throw ModelError(manifest.string() + ": not found (model_dir should hold face-api's face expression model)");
  try {
    return from_weights(load_weights_manifest(manifest));
  } catch (const ModelError& e) {
    const std::string what = e.what();
    if (what.rfind(manifest.string(), 0) == 0) throw;
    throw ModelError(manifest.string() + ": " + what);
  }
}

ExpressionNet ExpressionNet::from_weights(std::map<std::string, Tensor> weights) {
  ExpressionNet net;
  net.weights_ = std::move(weights);
  auto need = [&](const std::string& name, std::vector<int> shape) -> const Tensor* {
    auto it = net.weights_.find(name);
    if (it == net.weights_.end()) throw ModelError("weight '" + name + "' is missing");
    if (it->second.shape != shape) {
      auto str = [](const std::vector<int>& s) {
        std::string out = "[";
        for (std::size_t i = 0; i < s.size(); ++i) out += (i ? "," : "") + std::to_string(s[i]);
        return out + "]";
      };
      throw ModelError("weight '" + name + "' has shape " + str(it->second.shape) + ", expected " + str(shape));
    }
    return &it->second;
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
      const int pad = same_pad_before(side, out_side, 2, 3);
      depthwise_.assign(static_cast<std::size_t>(pixels) * 27, 0.0f);
      for (int oy = 0; oy < out_side; ++oy)
        for (int ox = 0; ox < out_side; ++ox)
          for (int ky = 0; ky < 3; ++ky)
            for (int kx = 0; kx < 3; ++kx) {
              const int iy = oy * 2 + ky - pad, ix = ox * 2 + kx - pad;
              if (iy < 0 || iy >= side || ix < 0 || ix >= side) continue;
              const float* src = &x_[(static_cast<std::size_t>(iy) * side + ix) * 3];
              float* dst = &depthwise_[(static_cast<std::size_t>(oy) * out_side + ox) * 27 + (ky * 3 + kx) * 3];
              std::copy(src, src + 3, dst);
            }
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

}  // namespace vita_face
