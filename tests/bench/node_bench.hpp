// Benchmarks of one plugin node called directly, as the runtime's node host calls it, without
// the bus in between: policy.dqn's decide (policy_decide.cpp) and language.template's
// generate (template_generate.cpp). The plugins are the real ones of the build.
#pragma once

#include "bench.hpp"

#include <vita/node.hpp>

#include <chrono>
#include <memory>
#include <string>

namespace vita_bench {

// A node of the built plugin `plugin`, configured as the host does: every default of its
// contract, then `params`.
std::shared_ptr<vita::Node> configured_node(const std::string& plugin, const nlohmann::json& params);

inline double us_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

// Prints one row "what  n  p50  p99  max" of a to_json(Stats) object.
void print_stats_row(const char* what, const nlohmann::json& stats);

nlohmann::json run_policy_decide(const Settings& settings);
nlohmann::json run_template_generate(const Settings& settings);
nlohmann::json run_moderation_check(const Settings& settings);
// actuator.qtrobot and sensor.ros_image against roscore and the fake QTrobot (ros_qtrobot.cpp).
nlohmann::json run_ros_qtrobot(const Settings& settings);

}  // namespace vita_bench
