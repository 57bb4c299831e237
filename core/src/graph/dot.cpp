#include <vita/core/graph.hpp>

#include <sstream>

namespace vita::core {

namespace {
// DOT record labels treat these characters as structure.
std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '{' || c == '}' || c == '|' || c == '<' || c == '>' || c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

std::string id(const std::string& s) { return "\"" + escape(s) + "\""; }

const char* colour(Kind kind) {
  switch (kind) {
    case Kind::sensor: return "#d8ecf8";
    case Kind::detector: return "#e4f4dc";
    case Kind::policy: return "#fbe8c8";
    case Kind::language: return "#efe0f5";
    case Kind::actuator: return "#f8dada";
    case Kind::utility: return "#eeeeee";
    case Kind::moderation: return "#fff3c4";
  }
  return "#ffffff";
}
}  // namespace

std::string to_dot(const PipelineSpec& spec, const ValidationResult& validated) {
  std::ostringstream dot;
  dot << "digraph " << id(spec.name) << " {\n"
      << "  rankdir=LR;\n  node [shape=record, style=filled, fontname=\"Helvetica\", fontsize=10];\n"
      << "  edge [fontname=\"Helvetica\", fontsize=9];\n";
  for (const NodeSpec& n : spec.nodes) {
    auto it = validated.nodes.find(n.id);
    if (it == validated.nodes.end()) {
      dot << "  " << id(n.id) << " [label=\"" << escape(n.id) << "\\n"
          << escape(n.plugin) << " (unresolved)\", fillcolor=\"#ffffff\", color=red];\n";
      continue;
    }
    const Contract& c = it->second.library->contract();
    std::string inputs, outputs;
    for (const auto& p : c.inputs) inputs += (inputs.empty() ? "" : "|") + ("<i_" + p.name + "> " + escape(p.name));
    for (const auto& s : c.offers)
      inputs += (inputs.empty() ? "" : "|") + ("<s_" + s.name + "> " + escape(s.name) + "()");
    for (const auto& p : c.outputs) outputs += (outputs.empty() ? "" : "|") + ("<o_" + p.name + "> " + escape(p.name));
    dot << "  " << id(n.id) << " [label=\"{{" << inputs << "}|" << escape(n.id) << "\\n"
        << escape(c.name) << "|{" << outputs << "}}\", fillcolor=\"" << colour(c.kind) << "\"];\n";
  }
  if (spec.tree.present) {
    std::string outputs;
    for (const auto& [topic, type] : validated.tree_outputs)
      outputs += (outputs.empty() ? "" : "|") + ("<o_" + topic + "> " + escape(topic));
    dot << "  \"tree\" [label=\"{behaviour tree\\n"
        << spec.tick_hz << " Hz|{" << outputs << "}}\", fillcolor=\"#fff6b0\"];\n";
  }
  auto type_of = [&](const std::string& node, const std::string& port) -> std::string {
    if (node == "tree") {
      auto t = validated.tree_outputs.find(port);
      return t == validated.tree_outputs.end() ? "?" : t->second;
    }
    auto it = validated.nodes.find(node);
    if (it == validated.nodes.end()) return "?";
    const PortSpec* p = it->second.library->contract().find_output(port);
    return p ? p->type : "?";
  };
  for (const NodeSpec& n : spec.nodes) {
    for (const InputSpec& in : n.inputs) {
      dot << "  " << id(in.from_node) << ":" << id("o_" + in.from_port) << " -> " << id(n.id) << ":"
          << id("i_" + in.port) << " [label=\"" << escape(type_of(in.from_node, in.from_port));
      if (in.policy == QueuePolicy::block) dot << " (block " << in.queue_size << ")";
      dot << "\"];\n";
    }
    for (const CallSpec& call : n.calls)
      dot << "  " << id(n.id) << " -> " << id(call.to_node) << ":" << id("s_" + call.to_service)
          << " [style=dashed, label=\"" << escape(call.service) << "\"];\n";
  }
  for (const auto& [source, loc] : validated.tree_requirements.subscriptions) {
    const auto slash = source.find('/');
    dot << "  " << id(source.substr(0, slash)) << ":" << id("o_" + source.substr(slash + 1))
        << " -> \"tree\" [color=\"#888888\"];\n";
  }
  for (const auto& use : validated.tree_requirements.services) {
    const auto slash = use.service.find('/');
    dot << "  \"tree\" -> " << id(use.service.substr(0, slash)) << ":" << id("s_" + use.service.substr(slash + 1))
        << " [style=dashed, color=\"#888888\"];\n";
  }
  dot << "}\n";
  return dot.str();
}

}  // namespace vita::core
