// What the tests of the OpenAI plugins share: the real plugin libraries, loaded and
// configured like the host does (defaults filled in from the contract), and the SDK's
// recording Context.
#pragma once

#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>

#include <cstdlib>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace vita_test {

inline std::string openai_fixture(const std::string& rel) {
  return std::string(VITA_SOURCE_DIR) + "/tests/fixtures/openai/" + rel;
}

// The SDK's recording context (vita/testing.hpp): publishes, log lines, and service calls
// answered by the test's `answer`.
using vita::testing::RecordingContext;

// A node of a real plugin library from the build tree, configured with the contract's
// defaults overlaid by `params` (the host does the same before configure()).
struct PluginNode {
  std::shared_ptr<const vita::core::PluginLibrary> library;
  std::shared_ptr<vita::Node> node;

  PluginNode(const std::string& plugin, const nlohmann::json& params) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    library = registry.load(plugin);
    nlohmann::json all = nlohmann::json::object();
    for (const auto& spec : library->contract().params)
      if (!spec.default_value.is_null()) all[spec.name] = spec.default_value;
    for (const auto& [k, v] : params.items()) {
      INFO("parameter " << k);
      REQUIRE(library->contract().find_param(k) != nullptr);
      all[k] = v;
    }
    for (const auto& spec : library->contract().params) {
      INFO("parameter " << spec.name << " = " << all.value(spec.name, nlohmann::json()).dump());
      if (all.contains(spec.name)) REQUIRE(vita::check_param(spec, all[spec.name]).empty());
    }
    node = library->create_node();
    node->configure(vita::Params(all, library->data_dir()));  // the host gives its data folder too
  }
};

// Sets an environment variable for one scope.
class EnvVar {
 public:
  EnvVar(std::string name, const std::optional<std::string>& value) : name_(std::move(name)) {
    if (value) ::setenv(name_.c_str(), value->c_str(), 1);
    else ::unsetenv(name_.c_str());
  }
  ~EnvVar() { ::unsetenv(name_.c_str()); }
  EnvVar(const EnvVar&) = delete;
  EnvVar& operator=(const EnvVar&) = delete;

 private:
  std::string name_;
};

inline vita::Message record(nlohmann::json fields) {
  vita::msg::Record r;
  r.fields = std::move(fields);
  return r.to_message();
}

inline vita::Message text_message(const std::string& s) {
  vita::msg::Text t;
  t.text = s;
  return t.to_message();
}

}  // namespace vita_test
