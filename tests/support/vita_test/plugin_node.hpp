// A node of a real plugin library, configured as the node host does it: every default of
// the plugin's contract, overlaid by the given parameters, and the library's data folder. For tests and benchmarks that
// call a node's handlers directly, without the runtime and the bus.
#pragma once

#include <vita/core/plugin_registry.hpp>
#include <vita/node.hpp>

#include <nlohmann/json.hpp>

#include <memory>
#include <string>

namespace vita::test {

inline std::shared_ptr<vita::Node> configured_node(vita::core::PluginRegistry& registry, const std::string& plugin,
                                                   const nlohmann::json& params) {
  auto library = registry.load(plugin);
  nlohmann::json full = nlohmann::json::object();
  for (const auto& p : library->contract().params)
    if (!p.default_value.is_null()) full[p.name] = p.default_value;
  full.update(params);
  auto node = library->create_node();  // keeps the library loaded
  node->configure(vita::Params(full, library->data_dir()));
  return node;
}

}  // namespace vita::test
