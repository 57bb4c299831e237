// `vita plugins`
#include "common.hpp"

#include <vita/core/plugin_registry.hpp>

#include <iostream>
#include <sstream>

namespace vita::cli {
namespace {

using namespace vita::core;
namespace fs = std::filesystem;

const char* kPluginsHelp = R"(vita plugins [--json] [--path DIR ...]

Lists every plugin found on the search path with its kind, ports, services and parameters
(from its contract), and every library that was refused with the reason.

  --json       print a JSON array of contracts instead
  --path DIR   search DIR first (repeatable)

Exit codes: 0 listed (even if some libraries were refused), 2 usage.
)";

std::string describe_ports(const std::vector<vita::PortSpec>& ports, bool inputs) {
  std::string out;
  for (const auto& p : ports)
    out += "      " + p.name + " : " + p.type + (inputs && !p.required ? " (optional)" : "") +
           (p.doc.empty() ? "" : "  - " + p.doc) + "\n";
  return out;
}

int cmd_plugins(const Args& args) {
  bool json = false;
  std::vector<fs::path> paths;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--json") json = true;
    else if (args[i] == "--path" && i + 1 < args.size()) paths.push_back(fs::absolute(args[++i]));
    else return usage_error("unknown argument " + args[i], kPluginsHelp);
  }
  PluginRegistry registry(paths);
  nlohmann::json listing = nlohmann::json::array();
  std::ostringstream text;
  for (const auto& name : registry.available()) {
    try {
      auto lib = registry.load(name);
      const vita::Contract& c = lib->contract();
      nlohmann::json entry = vita::to_json(c);
      entry["file"] = lib->path().string();
      nlohmann::json leaves = nlohmann::json::array();
      for (const auto* leaf : lib->leaf_types()) leaves.push_back({{"name", leaf->name}, {"summary", leaf->summary}});
      entry["tree_leaves"] = leaves;
      listing.push_back(entry);
      text << c.name << "  [" << vita::to_string(c.kind) << "]  " << c.summary << "\n"
           << "    file: " << lib->path().string() << "\n";
      if (!c.inputs.empty()) text << "    inputs:\n" << describe_ports(c.inputs, true);
      if (!c.outputs.empty()) text << "    outputs:\n" << describe_ports(c.outputs, false);
      for (const auto& s : c.offers) {
        text << "    offers " << s.name << "(" << s.request_type << ") -> " << s.reply_type << "\n";
        auto values = [&](const char* what, const vita::FieldValues& v) {
          if (!v.declared()) return;
          text << "      " << what << " " << v.field << ":";
          for (const auto& x : v.values) text << " " << x;
          text << "\n";
        };
        values("accepts", s.accepts);
        values("returns", s.returns);
      }
      for (const auto& s : c.calls) text << "    calls  " << s.name << "(" << s.request_type << ") -> " << s.reply_type << "\n";
      if (!c.params.empty()) text << "    params:\n";
      for (const auto& p : c.params) {
        text << "      " << p.name << " : " << vita::to_string(p.type);
        if (p.required()) text << " (required)";
        else text << " = " << p.default_value.dump();
        if (p.min || p.max)
          text << " in [" << (p.min ? std::to_string(*p.min) : "-inf") << ", " << (p.max ? std::to_string(*p.max) : "inf") << "]";
        if (!p.choices.empty()) {
          text << " one of";
          for (const auto& ch : p.choices) text << " " << ch;
        }
        text << "  - " << p.doc << "\n";
      }
      for (const auto* leaf : lib->leaf_types()) text << "    tree leaf " << leaf->name << "  - " << leaf->summary << "\n";
      text << "\n";
    } catch (const std::exception& e) {
      listing.push_back({{"name", name}, {"refused", e.what()}});
      text << name << "  [refused]  " << e.what() << "\n\n";
    }
  }
  if (json) {
    std::cout << listing.dump(2) << "\n";
  } else {
    std::cout << text.str();
    std::cout << "search path:";
    for (const auto& p : registry.search_paths()) std::cout << " " << p.string();
    std::cout << "\n";
  }
  return kOk;
}

const CommandRegistration registration({"plugins", "vita plugins [--json] [--path DIR ...]", kPluginsHelp, &cmd_plugins});

}  // namespace
}  // namespace vita::cli
