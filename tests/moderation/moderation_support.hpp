// Loads the real moderation.local library and calls its `check` service the way the session
// does, with a context that records nothing but publications.
#pragma once

#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace vita::test {

inline std::shared_ptr<const core::PluginLibrary> moderation_library() {
  static core::PluginRegistry registry({VITA_PLUGIN_DIR});
  return registry.load("moderation.local");
}

// Every declared parameter at its default, then `overrides`: what the host hands configure().
inline Params moderation_params(const nlohmann::json& overrides = nlohmann::json::object()) {
  nlohmann::json values = nlohmann::json::object();
  for (const auto& p : moderation_library()->contract().params) values[p.name] = p.default_value;
  for (const auto& [k, v] : overrides.items()) values[k] = v;
  return Params(values);
}

class Moderator {
 public:
  explicit Moderator(const nlohmann::json& overrides = nlohmann::json::object())
      : node_(moderation_library()->create_node()) {
    node_->configure(moderation_params(overrides));
  }

  // The `check` reply's fields.
  nlohmann::json check(const std::string& text) {
    msg::Text request;
    request.text = text;
    const Message reply = node_->on_request(ctx_, "check", request.to_message());
    REQUIRE(reply.type == "record");
    return msg::Record::from_message(reply).fields;
  }

  Node& node() { return *node_; }
  vita::testing::RecordingContext& ctx() { return ctx_; }

 private:
  std::shared_ptr<Node> node_;
  vita::testing::RecordingContext ctx_;
};

// The message configure() threw, or "" when it succeeded; `key` receives the ConfigError key.
inline std::string configure_error(const nlohmann::json& overrides, std::string* key = nullptr) {
  auto node = moderation_library()->create_node();
  try {
    node->configure(moderation_params(overrides));
  } catch (const ConfigError& e) {
    if (key) *key = e.key();
    return e.what();
  }
  return "";
}

// The rows of a tab-separated fixture under tests/fixtures/moderation, without blank lines and
// `#` comments; each row keeps its line number for messages.
struct TsvRow {
  int line = 0;
  std::vector<std::string> fields;
};

inline std::vector<TsvRow> read_fixture_tsv(const std::string& relative_path) {
  const std::string file = std::string(VITA_SOURCE_DIR) + "/tests/fixtures/moderation/" + relative_path;
  std::ifstream in(file);
  INFO(file);
  REQUIRE(in);
  std::vector<TsvRow> out;
  std::string row;
  int line = 0;
  while (std::getline(in, row)) {
    ++line;
    if (row.empty() || row[0] == '#') continue;
    TsvRow r{line, {}};
    std::size_t from = 0;
    for (auto tab = row.find('\t'); tab != std::string::npos; tab = row.find('\t', from)) {
      r.fields.push_back(row.substr(from, tab - from));
      from = tab + 1;
    }
    r.fields.push_back(row.substr(from));
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace vita::test
