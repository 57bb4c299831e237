#include "node_bench.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>

#include <cstdio>

namespace vita_bench {

std::shared_ptr<vita::Node> configured_node(const std::string& plugin, const nlohmann::json& params) {
  static vita::core::PluginRegistry registry({VITA_BENCH_REAL_PLUGIN_DIR});
  auto lib = registry.load(plugin);
  nlohmann::json full = nlohmann::json::object();
  for (const auto& p : lib->contract().params)
    if (!p.default_value.is_null()) full[p.name] = p.default_value;
  full.update(params);
  auto node = lib->create_node();
  node->configure(vita::Params(full));
  return node;
}

void print_stats_row(const char* what, const nlohmann::json& stats) {
  std::printf("  %-58s %6zu %10.1f %10.1f %10.1f\n", what, stats["n"].get<std::size_t>(),
              stats["p50_us"].get<double>(), stats["p99_us"].get<double>(), stats["max_us"].get<double>());
}

}  // namespace vita_bench
