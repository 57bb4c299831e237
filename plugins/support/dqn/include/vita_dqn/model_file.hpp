// The versioned model file (docs/policy-model-format.md) and atomic file replacement.
#pragma once

#include <vita_dqn/agent.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vita::dqn {

inline constexpr const char* kFormatName = "vita-dqn";
inline constexpr int kFormatVersion = 1;

// A model file that is missing, unreadable, corrupt or of another format or version. The
// message always starts with the file name.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Action names stored with the model so that a file says what its outputs mean.
const std::vector<std::string>& dialogue_action_names();

nlohmann::json model_to_json(const Agent& agent, const nlohmann::json& metadata = nlohmann::json::object());

struct LoadedModel {
  Agent agent;
  nlohmann::json metadata;
};

// Parses and checks a model document. `config` gives the hyper-parameters to learn with
// from now on. With `training_state` false only the networks are taken (optimiser, replay,
// counters and RNG start fresh, the RNG from `seed`); that is how a coachee starts from the
// generic model. `source` names the file in errors.
LoadedModel model_from_json(const nlohmann::json& doc, const std::string& source, const AgentConfig& config,
                            bool training_state, std::uint64_t seed);
// Reads and parses a model file; ModelError when it is missing or not JSON.
nlohmann::json read_model_document(const std::filesystem::path& file);
LoadedModel load_model(const std::filesystem::path& file, const AgentConfig& config, bool training_state,
                       std::uint64_t seed);
void save_model(const std::filesystem::path& file, const Agent& agent, const nlohmann::json& metadata);

// Now, as the model files' metadata stamps it ("created", "updated"): 2026-12-24T04:50:00Z.
std::string utc_timestamp();

}  // namespace vita::dqn
