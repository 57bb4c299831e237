// The one registration macro. In exactly one source file of a plugin library:
//
//   VITA_PLUGIN(MyNode)                 // MyNode has `static vita::Contract contract();`
//   VITA_PLUGIN(MyNode, my_leaf_types)  // also adds tree leaves: `const std::vector<vita::LeafType>& my_leaf_types();`
//
// It exports the single extern "C" symbol `vita_plugin_entry`, which returns the library's
// PluginDescriptor (see abi.hpp).
#pragma once

#include <vita/abi.hpp>
#include <vita/contract.hpp>
#include <vita/node.hpp>
#include <vita/tree_leaf.hpp>

#include <vector>

namespace vita::detail {

inline const std::vector<LeafType>& no_leaves() {
  static const std::vector<LeafType> none;
  return none;
}

template <typename NodeClass>
const PluginDescriptor* make_descriptor(const std::vector<LeafType>& (*leaves)()) {
  static const Contract contract = NodeClass::contract();
  static const std::vector<LeafType>& leaf_types = leaves();
  static const PluginDescriptor descriptor{
      VITA_PLUGIN_MAGIC,
      VITA_ABI_VERSION,
      VITA_SDK_VERSION,
      VITA_BUILD_ID,
      &contract,
      []() -> Node* { return new NodeClass(); },
      [](Node* node) { delete node; },
      leaf_types.empty() ? nullptr : leaf_types.data(),
      leaf_types.size(),
  };
  return &descriptor;
}

}  // namespace vita::detail

#define VITA_PLUGIN_SELECT(_1, _2, NAME, ...) NAME
#define VITA_PLUGIN_1(NodeClass) VITA_PLUGIN_2(NodeClass, ::vita::detail::no_leaves)
#define VITA_PLUGIN_2(NodeClass, leaves_fn)                                    \
  extern "C" VITA_EXPORT const ::vita::PluginDescriptor* vita_plugin_entry() { \
    return ::vita::detail::make_descriptor<NodeClass>(&leaves_fn);             \
  }
#define VITA_PLUGIN(...) VITA_PLUGIN_SELECT(__VA_ARGS__, VITA_PLUGIN_2, VITA_PLUGIN_1, unused)(__VA_ARGS__)
