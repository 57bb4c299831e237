// What the tests of the OpenAI plugins share: the real plugin libraries, loaded and
// configured like the host does (defaults filled in from the contract), and a Context that
// records what a node publishes and logs.
#pragma once

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <spdlog/logger.h>
#include <spdlog/sinks/ostream_sink.h>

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

class RecordingContext : public vita::Context {
 public:
  RecordingContext()
      : sink_(std::make_shared<spdlog::sinks::ostream_sink_mt>(log_)), logger_("openai_test", sink_) {
    logger_.set_level(spdlog::level::trace);
    sink_->set_level(spdlog::level::trace);
  }
  const std::string& node_id() const override { return id_; }
  spdlog::logger& log() override { return logger_; }
  void publish(std::string_view port, vita::Message message) override {
    published.emplace_back(std::string(port), message);
    if (on_publish) on_publish(std::string(port), message);
  }
  int add_timer(std::chrono::nanoseconds) override { return 1; }
  void cancel_timer(int) override {}
  void call(std::string_view service, vita::Message request, std::chrono::milliseconds deadline,
            vita::ReplyHandler on_reply) override {
    on_reply(call_sync(service, std::move(request), deadline));
  }
  vita::CallResult call_sync(std::string_view service, vita::Message request, std::chrono::milliseconds) override {
    calls.push_back(std::string(service));
    if (answer) return answer(std::string(service), request);
    vita::CallResult r;
    r.status = vita::CallResult::Status::not_connected;
    r.error = "service '" + std::string(service) + "' is not wired";
    return r;
  }
  void request_stop(std::string) override {}

  std::string logs() {
    logger_.flush();
    return log_.str();
  }
  std::vector<vita::msg::Utterance> sentences() const {
    std::vector<vita::msg::Utterance> out;
    for (const auto& [port, m] : published)
      if (port == "sentences") out.push_back(vita::msg::Utterance::from_message(m));
    return out;
  }

  std::vector<std::pair<std::string, vita::Message>> published;
  std::vector<std::string> calls;
  std::function<void(const std::string&, const vita::Message&)> on_publish;
  std::function<vita::CallResult(const std::string&, const vita::Message&)> answer;

 private:
  std::string id_ = "openai_under_test";
  std::ostringstream log_;
  std::shared_ptr<spdlog::sinks::ostream_sink_mt> sink_;
  spdlog::logger logger_;
};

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
    node->configure(vita::Params(all));
  }
};

// Sets an environment variable for one scope.
class EnvVar {
 public:
  EnvVar(std::string name, const std::optional<std::string>& value) : name_(std::move(name)) {
    if (value)
      ::setenv(name_.c_str(), value->c_str(), 1);
    else
      ::unsetenv(name_.c_str());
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
