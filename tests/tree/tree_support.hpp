// Test doubles for the behaviour tree: an in-memory TreeIO, a hand-driven clock and a
// builder for TreeSpec (what the pipeline loader would hand over).
#pragma once

#include <vita/core/tree/tree.hpp>

#include "../../core/src/tree/clock.hpp"

#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <catch2/catch.hpp>

#include <deque>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace vita::test {

using nlohmann::json;
using core::bt::Tree;

class MemoryIO : public core::bt::TreeIO {
 public:
  struct Published {
    std::string topic;
    Message message;
  };
  struct Call {
    std::string service;
    Message request;
    std::chrono::milliseconds deadline{};
    bool cancelled = false;
    std::optional<CallResult> result;
  };

  void publish(const std::string& topic, Message message) override { published.push_back({topic, std::move(message)}); }
  std::optional<Message> take(const std::string& source) override {
    ++takes;
    auto& q = queues[source];
    if (q.empty()) return std::nullopt;
    Message m = std::move(q.front());
    q.pop_front();
    return m;
  }
  void discard(const std::string& source) override {
    discarded.push_back(source);
    queues[source].clear();
  }
  std::uint64_t call(const std::string& service, Message request, std::chrono::milliseconds deadline) override {
    const std::uint64_t id = next_call++;
    calls[id] = Call{service, std::move(request), deadline, false, std::nullopt};
    if (auto it = auto_answers.find(service); it != auto_answers.end()) calls[id].result = it->second;
    return id;
  }
  std::optional<CallResult> reply(std::uint64_t call_id) override {
    auto it = calls.find(call_id);
    if (it == calls.end()) return std::nullopt;
    return it->second.result;
  }
  void cancel(std::uint64_t call_id) override { calls.at(call_id).cancelled = true; }

  // A message from `source` ("node/port"), numbered per source like the bus does.
  void feed(const std::string& source, json body, std::string type = "record") {
    Message m;
    m.type = std::move(type);
    m.body = std::move(body);
    m.header.seq = ++seqs[source];
    m.header.source = source;
    queues[source].push_back(std::move(m));
  }
  std::size_t queued(const std::string& source) { return queues[source].size(); }

  // Answers the most recent call of `service`.
  void answer(const std::string& service, CallResult result) {
    for (auto it = calls.rbegin(); it != calls.rend(); ++it)
      if (it->second.service == service) {
        it->second.result = std::move(result);
        return;
      }
    throw std::runtime_error("no call of " + service);
  }
  const Call& last_call() const { return calls.rbegin()->second; }

  static CallResult ok(json body) {
    CallResult r;
    r.reply.type = "record";
    r.reply.body = std::move(body);
    return r;
  }
  static CallResult failed(CallResult::Status status, std::string error) {
    CallResult r;
    r.status = status;
    r.error = std::move(error);
    return r;
  }

  std::vector<Published> published;
  std::map<std::string, std::deque<Message>> queues;
  std::map<std::string, std::uint64_t> seqs;
  std::vector<std::string> discarded;
  std::map<std::uint64_t, Call> calls;
  std::map<std::string, CallResult> auto_answers;  // answered as soon as called
  std::uint64_t next_call = 1;
  int takes = 0;
};

class FakeClock {
 public:
  core::bt::ClockFn fn() {
    return [this] { return now_; };
  }
  void advance(long long ms) { now_ += std::chrono::milliseconds(ms); }

 private:
  std::chrono::steady_clock::time_point now_{std::chrono::seconds(1000)};
};

// Builds a TreeSpec the way the loader does: locations are fake but distinct per node and
// argument ("tree.toml", one line per node, columns per argument).
class SpecBuilder {
 public:
  explicit SpecBuilder(std::string root = "main") {
    spec.present = true;
    spec.root = std::move(root);
    spec.loc = {"tree.toml", 1, 1};
  }
  SpecBuilder& node(const std::string& id, const std::string& type, json args = json::object(),
                    std::vector<std::string> children = {}) {
    core::TreeNodeSpec n;
    n.id = id;
    n.type = type;
    n.args = std::move(args);
    n.children = std::move(children);
    n.loc = {"tree.toml", ++line_, 1};
    int column = 10;
    for (auto it = n.args.begin(); it != n.args.end(); ++it) n.arg_locs[it.key()] = {"tree.toml", line_, column++};
    if (!n.children.empty()) n.arg_locs["children"] = {"tree.toml", line_, 99};
    spec.nodes[id] = std::move(n);
    return *this;
  }
  core::TreeSpec spec;

 private:
  int line_ = 1;
};

struct Change {
  std::string id;
  Status from;
  Status to;
  std::uint64_t tick;
  bool operator==(const Change& o) const { return id == o.id && from == o.from && to == o.to && tick == o.tick; }
};

inline std::ostream& operator<<(std::ostream& os, const Change& c) {
  return os << c.id << ":" << to_string(c.from) << "->" << to_string(c.to) << "@" << c.tick;
}

// A built tree with its IO, clock, status-change record and captured log lines.
struct Harness {
  explicit Harness(const core::TreeSpec& spec, const core::bt::LeafRegistry& leaves = {},
                   json blackboard = json::object())
      : sink(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(64)),
        logger(std::make_shared<spdlog::logger>("tree-test", sink)) {
    logger->set_level(spdlog::level::trace);
    logger->set_pattern("%l %v");
    core::bt::ClockOverride use(clock.fn());
    tree = Tree::build(spec, leaves, io, logger, std::move(blackboard));
    tree->on_status_change([this](const core::bt::StatusChange& c) {
      changes.push_back({c.node_id, c.from, c.to, c.tick});
      types[c.node_id] = c.type;
    });
  }
  Status tick() { return tree->tick(); }
  json bb(const std::string& key) const { return tree->blackboard().get(key); }
  Status status_of(const std::string& id) const {
    Status s = Status::idle;
    for (const auto& c : changes)
      if (c.id == id) s = c.to;
    return s;
  }
  bool changed(const std::string& id, Status from, Status to) const {
    for (const auto& c : changes)
      if (c.id == id && c.from == from && c.to == to) return true;
    return false;
  }
  std::vector<std::string> log_lines() const { return sink->last_formatted(); }

  MemoryIO io;
  FakeClock clock;
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink;
  std::shared_ptr<spdlog::logger> logger;
  std::unique_ptr<Tree> tree;
  std::vector<Change> changes;
  std::map<std::string, std::string> types;
};

}  // namespace vita::test

namespace Catch {
template <>
struct StringMaker<vita::Status> {
  static std::string convert(vita::Status s) { return std::string(vita::to_string(s)); }
};
}  // namespace Catch
