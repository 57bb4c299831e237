#include <vita/core/diagnostics.hpp>
#include <vita/core/pipeline_spec.hpp>

#include <vita_toml_read/read.hpp>

namespace vita::core {

std::string Diagnostic::str() const {
  std::string out;
  if (!loc.file.empty()) out += toml_read::where(loc.file, loc.line, loc.column) + ": ";
  out += "error: ";
  if (!key.empty()) out += key + ": ";
  out += message;
  return out;
}

const NodeSpec* PipelineSpec::find_node(const std::string& node_id) const {
  for (const auto& n : nodes)
    if (n.id == node_id) return &n;
  return nullptr;
}

std::string_view to_string(Transport t) {
  switch (t) {
    case Transport::inproc: return "inproc";
    case Transport::ipc: return "ipc";
    case Transport::tcp: return "tcp";
  }
  return "unknown";
}

std::string_view to_string(QueuePolicy p) { return p == QueuePolicy::block ? "block" : "drop_oldest"; }

}  // namespace vita::core
