// A vita::Context for tests that call a node's handlers directly (configure, start,
// on_message, stop) without the runtime: it keeps what the node publishes, by port, and logs
// nowhere; timers and calls do nothing.
#pragma once

#include <vita/messages.hpp>
#include <vita/node.hpp>

#include <spdlog/logger.h>
#include <spdlog/sinks/null_sink.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace vita::test {

class KeepingContext : public vita::Context {
 public:
  explicit KeepingContext(std::string id) : id_(std::move(id)), logger_(id_, std::make_shared<spdlog::sinks::null_sink_mt>()) {}

  const std::string& node_id() const override { return id_; }
  spdlog::logger& log() override { return logger_; }
  void publish(std::string_view port, vita::Message m) override { published.emplace_back(std::string(port), std::move(m)); }
  int add_timer(std::chrono::nanoseconds) override { return 1; }
  void cancel_timer(int) override {}
  void call(std::string_view, vita::Message, std::chrono::milliseconds, vita::ReplyHandler) override {}
  vita::CallResult call_sync(std::string_view, vita::Message, std::chrono::milliseconds) override { return {}; }
  void request_stop(std::string) override {}

  // What was published on `port`, in order, as messages or decoded (FeatureVector, Event, ...).
  template <typename Decoded = vita::Message>
  std::vector<Decoded> on(const std::string& port) const {
    std::vector<Decoded> out;
    for (const auto& [p, m] : published) {
      if (p != port) continue;
      if constexpr (std::is_same_v<Decoded, vita::Message>)
        out.push_back(m);
      else
        out.push_back(Decoded::from_message(m));
    }
    return out;
  }

  std::vector<std::pair<std::string, vita::Message>> published;

 private:
  std::string id_;
  spdlog::logger logger_;
};

}  // namespace vita::test
