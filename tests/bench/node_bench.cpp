#include "node_bench.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita_test/plugin_node.hpp>

#include <cstdio>

namespace vita_bench {

std::shared_ptr<vita::Node> configured_node(const std::string& plugin, const nlohmann::json& params) {
  static vita::core::PluginRegistry registry({VITA_BENCH_REAL_PLUGIN_DIR});
  return vita::test::configured_node(registry, plugin, params);
}

void print_stats_row(const char* what, const nlohmann::json& stats) {
  std::printf("  %-58s %6zu %10.1f %10.1f %10.1f\n", what, stats["n"].get<std::size_t>(), stats["p50_us"].get<double>(),
              stats["p99_us"].get<double>(), stats["max_us"].get<double>());
}

}  // namespace vita_bench
