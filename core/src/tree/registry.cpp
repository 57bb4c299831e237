#include "tree_node.hpp"

#include <vita/messages.hpp>

#include <algorithm>

namespace vita::core::bt {

ArgSpec arg(std::string name, ParamType type, std::string doc) {
  ArgSpec a;
  a.spec.name = std::move(name);
  a.spec.type = type;
  a.spec.doc = std::move(doc);
  return a;
}

ArgSpec arg(std::string name, ParamType type, nlohmann::json def, std::string doc) {
  ArgSpec a = arg(std::move(name), type, std::move(doc));
  a.spec.default_value = std::move(def);
  return a;
}

ArgSpec optional_arg(std::string name, ParamType type, std::string doc) {
  ArgSpec a = arg(std::move(name), type, std::move(doc));
  a.optional = true;
  return a;
}

ArgSpec any_arg(std::string name, bool optional, std::string doc) {
  ArgSpec a = arg(std::move(name), ParamType::table, std::move(doc));
  a.any_type = true;
  a.optional = optional;
  return a;
}

const ArgSpec* NodeKind::find_arg(std::string_view arg_name) const {
  for (const auto& a : args)
    if (a.spec.name == arg_name) return &a;
  return nullptr;
}

const std::vector<const NodeKind*>& builtin_kinds() {
  static const std::vector<const NodeKind*> kinds = {
      &sequence_kind(), &fallback_kind(),       &parallel_kind(),       &repeat_kind(),         &retry_kind(),
      &timeout_kind(),  &inverter_kind(),       &force_success_kind(),  &force_failure_kind(),  &condition_kind(),
      &publish_kind(),  &wait_message_kind(),   &call_service_kind(),   &set_blackboard_kind(), &wait_kind(),
      &log_kind(),      &always_success_kind(), &always_failure_kind(),
  };
  return kinds;
}

std::optional<NodeKind> find_kind(const std::string& type, const LeafRegistry& leaves) {
  for (const NodeKind* k : builtin_kinds())
    if (k->name == type) return *k;
  auto it = leaves.find(type);
  if (it == leaves.end() || it->second.type == nullptr) return std::nullopt;
  const LeafType& leaf = *it->second.type;
  NodeKind k;
  k.name = leaf.name.empty() ? type : leaf.name;
  k.category = Category::action;
  k.summary = leaf.summary;
  for (const auto& p : leaf.params) k.args.push_back(ArgSpec{p, false, false});
  k.leaf = &leaf;
  k.leaf_data_dir = it->second.data_dir;
  return k;
}

nlohmann::json args_with_defaults(const NodeKind& kind, const TreeNodeSpec& node) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& a : kind.args) {
    auto it = node.args.find(a.spec.name);
    if (it != node.args.end()) out[a.spec.name] = *it;
    else if (!a.spec.default_value.is_null()) out[a.spec.name] = a.spec.default_value;
  }
  return out;
}

void KindCheck::error(const std::string& arg_name, const std::string& message) const {
  Diagnostic d;
  auto it = node.arg_locs.find(arg_name);
  d.loc = it != node.arg_locs.end() ? it->second : node.loc;
  d.key = "tree.nodes." + node.id + (arg_name.empty() ? "" : "." + arg_name);
  d.message = message;
  out.push_back(std::move(d));
}

bool is_endpoint(const std::string& s) {
  const auto slash = s.find('/');
  return slash != std::string::npos && slash > 0 && slash + 1 < s.size() && s.find('/', slash + 1) == std::string::npos;
}

void check_message_type(const KindCheck& c, const std::string& arg_name) {
  const std::string type = c.args.value(arg_name, std::string("record"));
  if (msg::is_known_type(type) && type != "any") return;
  std::string list;
  for (const auto& t : msg::known_types())
    if (t != "any") list += (list.empty() ? "" : ", ") + t;
  c.error(arg_name, "unknown message type '" + type + "' (known: " + list + ")");
}

}  // namespace vita::core::bt
