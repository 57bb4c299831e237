#include <vita/core/toml_util.hpp>

#include <vita_toml_read/value.hpp>

#include <sstream>

namespace vita::core::config {

namespace {
template <typename T>
std::string via_stream(const T& v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

// `depth` counts the tables and arrays around `node`, the document itself not included.
nlohmann::json to_json_at(const toml::node& node, std::size_t depth) {
  using nlohmann::json;
  if ((node.is_table() || node.is_array()) && depth + 1 > toml_read::kMaxNesting) throw toml_read::TooDeep();
  switch (node.type()) {
    case toml::node_type::table: {
      json out = json::object();
      for (auto&& [k, v] : *node.as_table()) out[std::string(k.str())] = to_json_at(v, depth + 1);
      return out;
    }
    case toml::node_type::array: {
      json out = json::array();
      for (auto&& v : *node.as_array()) out.push_back(to_json_at(v, depth + 1));
      return out;
    }
    case toml::node_type::string: return node.as_string()->get();
    case toml::node_type::integer: return node.as_integer()->get();
    case toml::node_type::floating_point: return node.as_floating_point()->get();
    case toml::node_type::boolean: return node.as_boolean()->get();
    case toml::node_type::date: return via_stream(node.as_date()->get());
    case toml::node_type::time: return via_stream(node.as_time()->get());
    case toml::node_type::date_time: return via_stream(node.as_date_time()->get());
    case toml::node_type::none: break;
  }
  return nullptr;
}

}  // namespace

nlohmann::json to_json(const toml::node& node) { return to_json_at(node, 0); }

SourceLoc loc_of(const toml::source_region& region, const std::string& file) {
  toml_read::Place at = toml_read::place(file, region);
  return SourceLoc{std::move(at.file), at.line, at.column};
}

std::string shown(const toml::node& node) { return to_json(node).dump(); }

}  // namespace vita::core::config
