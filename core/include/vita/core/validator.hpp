// Checks a loaded PipelineSpec against the plugins' contracts before anything starts: unknown
// plugins, parameters (unknown, mistyped, out of range, missing), wiring (unknown node, port
// or service, type mismatch, required input or call left unconnected), and the behaviour
// tree (unknown node types, children, leaf arguments, topics and services). Reports every
// problem, not only the first.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/tree/tree.hpp>

#include <map>
#include <memory>
#include <string>

namespace vita::core {

// A node ready to instantiate: its library and its complete, checked parameters.
struct ResolvedNode {
  const NodeSpec* spec = nullptr;
  std::shared_ptr<const PluginLibrary> library;
  Params params;  // every declared parameter, defaulted, paths made absolute
};

struct ValidationResult {
  Diagnostics errors;
  std::map<std::string, ResolvedNode> nodes;  // by id, for those that resolved
  // Outputs the behaviour tree publishes ("tree/<topic>") with their message types.
  std::map<std::string, std::string> tree_outputs;
  // Leaf types plugins add (from every node's library and [pipeline] leaf_plugins), and what
  // the tree reads and calls; the runtime builds and wires the tree from these.
  bt::LeafRegistry leaves;
  std::vector<std::shared_ptr<const PluginLibrary>> leaf_libraries;  // keeps leaf code loaded
  bt::TreeRequirements tree_requirements;
  bool ok() const { return errors.empty(); }
};

ValidationResult validate(const PipelineSpec& spec, PluginRegistry& registry);

}  // namespace vita::core
