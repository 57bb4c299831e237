// The binary model file (docs/rupture.md, "Model file"): magic, version, a JSON header that
// describes the networks, their weights as float64, and an FNV-1a checksum of all of it.
#include <vita_seqnn/model_file.hpp>

#include <vita_atomic_file/write.hpp>

#include <bit>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>

namespace vita::seqnn {

static_assert(std::endian::native == std::endian::little, "the model file's numbers are little-endian");

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr std::size_t kMagicSize = sizeof kModelMagic;

std::uint64_t fnv1a(const char* data, std::size_t n) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 0x100000001b3ULL;
  }
  return h;
}

template <typename T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

template <typename T>
T get(const std::string& in, std::size_t at) {
  T value;
  std::memcpy(&value, in.data() + at, sizeof(T));
  return value;
}

json row_json(const Eigen::RowVectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

json network_header(const NamedNetwork& named) {
  const Network& net = named.network;
  const Architecture& a = net.architecture();
  json params = json::array();
  for (std::size_t k = 0; k < net.parameters().size(); ++k)
    params.push_back({{"name", net.parameter_names()[k]},
                      {"rows", net.parameters()[k].rows()},
                      {"cols", net.parameters()[k].cols()}});
  return {{"name", named.name},          {"model", model_name(a)},       {"inputs", a.inputs},
          {"hidden", a.hidden},          {"layers", a.layers},           {"dropout", a.dropout},
          {"input_names", net.inputs()}, {"mean", row_json(net.mean())}, {"sd", row_json(net.sd())},
          {"parameters", params}};
}

[[noreturn]] void refuse(const fs::path& file, const std::string& reason) {
  throw ModelFileError(file.string() + ": " + reason);
}

Eigen::RowVectorXd row_from(const json& j) {
  const auto v = j.get<std::vector<double>>();
  return Eigen::Map<const Eigen::RowVectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// One network from its header entry, its weights read from `in` at `at` (advanced past them).
NamedNetwork network_from(const json& h, const std::string& in, std::size_t& at, std::size_t end) {
  Architecture a;
  set_model_name(a, h.at("model").get<std::string>());
  a.inputs = h.at("inputs").get<int>();
  a.hidden = h.at("hidden").get<int>();
  a.layers = h.at("layers").get<int>();
  a.dropout = h.at("dropout").get<double>();
  NamedNetwork named{h.at("name").get<std::string>(), Network(a, 0)};
  Network& net = named.network;
  net.set_inputs(h.at("input_names").get<std::vector<std::string>>());
  net.set_normalisation(row_from(h.at("mean")), row_from(h.at("sd")));
  const json& params = h.at("parameters");
  if (params.size() != net.parameters().size())
    throw std::invalid_argument(std::to_string(params.size()) + " parameter tensors for a " + model_name(a) +
                                " of this shape, which has " + std::to_string(net.parameters().size()));
  for (std::size_t k = 0; k < params.size(); ++k) {
    Eigen::MatrixXd& p = net.parameters()[k];
    const std::string name = params[k].at("name").get<std::string>();
    if (name != net.parameter_names()[k] || params[k].at("rows").get<Eigen::Index>() != p.rows() ||
        params[k].at("cols").get<Eigen::Index>() != p.cols())
      throw std::invalid_argument("parameter " + std::to_string(k) + " is " + name + " " + params[k].at("rows").dump() +
                                  "x" + params[k].at("cols").dump() + "; this " + model_name(a) + " has " +
                                  net.parameter_names()[k] + " " + std::to_string(p.rows()) + "x" +
                                  std::to_string(p.cols()));
    const std::size_t bytes = static_cast<std::size_t>(p.size()) * sizeof(double);
    if (at + bytes > end) throw std::invalid_argument("more parameters than the weights hold");
    // Row-major in the file (as PyTorch and NumPy lay them out).
    for (Eigen::Index r = 0; r < p.rows(); ++r)
      for (Eigen::Index c = 0; c < p.cols(); ++c, at += sizeof(double)) p(r, c) = get<double>(in, at);
  }
  return named;
}

}  // namespace

const Network& Model::network(const std::string& name) const {
  std::string names;
  for (const auto& n : networks) {
    if (n.name == name) return n.network;
    names += (names.empty() ? "" : ", ") + n.name;
  }
  throw std::out_of_range("no network '" + name + "' in the model (it holds " + names + ")");
}

void save_model(const fs::path& file, const Model& model) {
  if (!model.metadata.is_object()) throw std::invalid_argument(file.string() + ": the metadata must be a JSON object");
  json header = {{"networks", json::array()}, {"metadata", model.metadata}};
  std::set<std::string> seen;
  std::size_t values = 0;
  for (const auto& named : model.networks) {
    if (named.name.empty()) throw std::invalid_argument(file.string() + ": a network without a name");
    if (!seen.insert(named.name).second)
      throw std::invalid_argument(file.string() + ": network '" + named.name + "' twice");
    if (named.network.inputs().empty())
      throw std::invalid_argument(file.string() + ": network '" + named.name + "' has no input names");
    header["networks"].push_back(network_header(named));
    values += static_cast<std::size_t>(named.network.parameter_count());
  }
  if (model.networks.empty()) throw std::invalid_argument(file.string() + ": a model without a network");
  const std::string text = header.dump();
  std::string out(kModelMagic, kMagicSize);
  put<std::uint32_t>(out, kModelFormatVersion);
  put<std::uint64_t>(out, text.size());
  out += text;
  put<std::uint64_t>(out, values);
  for (const auto& named : model.networks)
    for (const auto& p : named.network.parameters())
      for (Eigen::Index r = 0; r < p.rows(); ++r)
        for (Eigen::Index c = 0; c < p.cols(); ++c) put<double>(out, p(r, c));
  put<std::uint64_t>(out, fnv1a(out.data(), out.size()));
  try {
    vita::atomic_file::write_file(file, out);
  } catch (const std::runtime_error& e) {
    throw ModelFileError(e.what());
  }
}

Model load_model(const fs::path& file) {
  std::ifstream stream(file, std::ios::binary);
  if (!stream) refuse(file, std::string("cannot open: ") + std::strerror(errno));
  const std::string in{std::istreambuf_iterator<char>(stream), {}};
  if (stream.bad()) refuse(file, "cannot read");
  const std::string magic(kModelMagic, kMagicSize);
  if (in.size() < kMagicSize) {
    if (!in.empty() && magic.compare(0, in.size(), in) == 0)
      refuse(file, "truncated (" + std::to_string(in.size()) + " bytes)");
    refuse(file, "not a vita-seqnn model file (it does not start with " + magic + ")");
  }
  if (in.compare(0, kMagicSize, magic) != 0)
    refuse(file, "not a vita-seqnn model file (it does not start with " + magic + ")");
  auto need = [&](std::size_t bytes, const char* what) {
    if (in.size() < bytes)
      refuse(file, "truncated: " + std::to_string(in.size()) + " bytes, " + what + " needs " + std::to_string(bytes));
  };
  need(12, "the format version");
  const auto version = get<std::uint32_t>(in, kMagicSize);
  if (version != kModelFormatVersion)
    refuse(file, "format version " + std::to_string(version) + "; this build reads version " +
                     std::to_string(kModelFormatVersion));
  need(20, "the header's length");
  const auto header_size = get<std::uint64_t>(in, 12);
  if (header_size > in.size()) need(in.size() + 1, "the header");
  const std::size_t values_at = 20 + static_cast<std::size_t>(header_size);
  need(values_at + 8, "the header and the weight count");
  const auto values = get<std::uint64_t>(in, values_at);
  if (values > in.size() / sizeof(double)) need(in.size() + 1, "the weights");
  const std::size_t weights_at = values_at + 8, checksum_at = weights_at + values * sizeof(double);
  need(checksum_at + 8, "the weights and the checksum");
  if (in.size() > checksum_at + 8)
    refuse(file, std::to_string(in.size() - checksum_at - 8) + " bytes after the checksum");
  if (get<std::uint64_t>(in, checksum_at) != fnv1a(in.data(), checksum_at))
    refuse(file, "checksum mismatch: the file is corrupt");

  Model model;
  try {
    const json header = json::parse(in.substr(20, static_cast<std::size_t>(header_size)));
    model.metadata = header.at("metadata");
    if (!model.metadata.is_object()) throw std::invalid_argument("the metadata is not a JSON object");
    std::size_t at = weights_at;
    for (const json& h : header.at("networks")) model.networks.push_back(network_from(h, in, at, checksum_at));
    if (at != checksum_at)
      throw std::invalid_argument(std::to_string((checksum_at - at) / sizeof(double)) +
                                  " weights more than the networks have");
  } catch (const std::exception& e) {
    refuse(file, std::string("header: ") + e.what());
  }
  return model;
}

Model load_model(const fs::path& file, const std::map<std::string, std::vector<std::string>>& expected_inputs) {
  Model model = load_model(file);
  check_inputs(file, model, expected_inputs);
  return model;
}

void check_inputs(const fs::path& file, const Model& model,
                  const std::map<std::string, std::vector<std::string>>& expected_inputs) {
  for (const auto& [name, expected] : expected_inputs) {
    const Network* net = nullptr;
    try {
      net = &model.network(name);
    } catch (const std::out_of_range& e) {
      refuse(file, e.what());
    }
    const auto& have = net->inputs();
    if (have.size() != expected.size())
      refuse(file, "network '" + name + "' has " + std::to_string(have.size()) + " inputs; expected " +
                       std::to_string(expected.size()));
    for (std::size_t i = 0; i < have.size(); ++i)
      if (have[i] != expected[i])
        refuse(file, "network '" + name + "' input " + std::to_string(i + 1) + " is '" + have[i] + "'; expected '" +
                         expected[i] + "'");
  }
}

}  // namespace vita::seqnn
