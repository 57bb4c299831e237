// The rupture model file (docs/rupture.md, "Model file"): one or more named networks, each
// with its architecture, input feature names, normalisation and weights, plus a JSON object
// of metadata. Binary, versioned, checksummed, written atomically.
#pragma once

#include <vita_seqnn/network.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::seqnn {

inline constexpr char kModelMagic[8] = {'V', 'I', 'T', 'A', 'S', 'E', 'Q', 'N'};
inline constexpr std::uint32_t kModelFormatVersion = 1;

// A model file that cannot be read or is refused; the message starts with the file's name and
// says why.
class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct NamedNetwork {
  std::string name;  // e.g. "audio", "face", "early"
  Network network;
};

struct Model {
  std::vector<NamedNetwork> networks;
  nlohmann::json metadata = nlohmann::json::object();  // the training tool's (fusion, window, threshold, ...)

  // The network called `name`; std::out_of_range naming it and the names there are otherwise.
  const Network& network(const std::string& name) const;
};

// Writes `model` to `file` atomically (a temporary file in the same folder, renamed over it).
// Every network must have its input names set; names must be unique and non-empty; metadata
// must be an object. std::invalid_argument or ModelFileError (I/O) otherwise.
void save_model(const std::filesystem::path& file, const Model& model);

// Reads a model file. Refuses (ModelFileError) a missing or unreadable file, another magic or
// format version, a truncated file, a checksum mismatch, or a header that does not describe
// the weights.
Model load_model(const std::filesystem::path& file);

// The same, and refuses the file unless it holds a network of each expected name whose input
// names are exactly the expected ones, in that order.
Model load_model(const std::filesystem::path& file,
                 const std::map<std::string, std::vector<std::string>>& expected_inputs);
// That check on a model already read from `file` (for a caller that learns from the metadata
// which networks to expect); ModelFileError naming the file.
void check_inputs(const std::filesystem::path& file, const Model& model,
                  const std::map<std::string, std::vector<std::string>>& expected_inputs);

}  // namespace vita::seqnn
