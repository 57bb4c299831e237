// Shared helpers of the plugin tests: temporary directories, environment overrides and the
// small host-side fakes a node or leaf needs to run outside the runtime.
#pragma once

#include <vita/node.hpp>
#include <vita/testing.hpp>
#include <vita/tree_leaf.hpp>
#include <vita_test/temp_dir.hpp>

#include <spdlog/logger.h>
#include <spdlog/sinks/null_sink.h>

#include <unistd.h>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace vita::test {

// Sets (or unsets, with nullopt) an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(std::string name, std::optional<std::string> value) : name_(std::move(name)) {
    if (const char* old = std::getenv(name_.c_str())) old_ = old;
    if (value) ::setenv(name_.c_str(), value->c_str(), 1);
    else ::unsetenv(name_.c_str());
  }
  ~ScopedEnv() {
    if (old_) ::setenv(name_.c_str(), old_->c_str(), 1);
    else ::unsetenv(name_.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::string name_;
  std::optional<std::string> old_;
};

inline std::shared_ptr<spdlog::logger> null_logger() {
  static auto logger = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  return logger;
}

class MapBlackboard : public Blackboard {
 public:
  const nlohmann::json* find(std::string_view key) const override {
    auto it = values_.find(std::string(key));
    return it == values_.end() ? nullptr : &it->second;
  }
  void set(std::string_view key, nlohmann::json value) override { values_[std::string(key)] = std::move(value); }
  void erase(std::string_view key) override { values_.erase(std::string(key)); }

 private:
  std::map<std::string, nlohmann::json> values_;
};

class FakeLeafContext : public LeafContext {
 public:
  Blackboard& blackboard() override { return board; }
  spdlog::logger& log() override { return *null_logger(); }
  std::chrono::steady_clock::time_point now() const override { return std::chrono::steady_clock::now(); }
  MapBlackboard board;
};

}  // namespace vita::test
