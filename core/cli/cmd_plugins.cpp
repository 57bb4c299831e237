// `vita plugins`
#include "common.hpp"

#include <vita/core/plugin_registry.hpp>

#include <algorithm>
#include <iostream>
#include <sstream>

namespace vita::cli {
namespace {

using namespace vita::core;
namespace fs = std::filesystem;

const char* kPluginsHelp = R"(vita plugins [NAME] [--json] [--path DIR ...]

Lists every plugin found on the search path with its kind, ports, services and parameters
(from its contract), and every library that was refused with the reason. With NAME (for
example policy.dqn), shows that plugin only.

  --json       print a JSON array of contracts instead
  --path DIR   search DIR first (repeatable)

Exit codes: 0 listed (even if some libraries were refused), 1 no plugin NAME or NAME was
refused, 2 usage.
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
  std::string only;
  std::vector<fs::path> paths;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--json") json = true;
    else if (args[i] == "--path" && i + 1 < args.size()) paths.push_back(fs::absolute(args[++i]));
    else if (args[i].rfind("--", 0) != 0 && only.empty()) only = args[i];
    else if (args[i].rfind("--", 0) != 0)
      return usage_error("vita plugins takes one NAME, got also " + args[i], kPluginsHelp);
    else return usage_error("unknown argument " + args[i], kPluginsHelp);
  }
  PluginRegistry registry(paths);
  std::vector<std::string> names = registry.available();
  if (!only.empty()) {
    if (std::find(names.begin(), names.end(), only) == names.end()) {
      std::string known;
      for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
      std::cerr << "vita: no plugin '" << only
                << "' on the search path; available: " << (known.empty() ? "(none)" : known) << "\n";
      return kInvalid;
    }
    names = {only};
  }
  bool refused = false;
  nlohmann::json listing = nlohmann::json::array();
  std::ostringstream text;
  for (const auto& name : names) {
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
      for (const auto& s : c.calls)
        text << "    calls  " << s.name << "(" << s.request_type << ") -> " << s.reply_type << "\n";
      if (!c.params.empty()) text << "    params:\n";
      for (const auto& p : c.params) {
        text << "      " << p.name << " : " << vita::to_string(p.type);
        if (p.required()) text << " (required)";
        else text << " = " << p.default_value.dump();
        text << vita::range_text(p);
        if (!p.choices.empty()) {
          text << " one of";
          for (const auto& ch : p.choices) text << " " << ch;
        }
        text << "  - " << p.doc << "\n";
      }
      for (const auto* leaf : lib->leaf_types())
        text << "    tree leaf " << leaf->name << "  - " << leaf->summary << "\n";
      text << "\n";
    } catch (const std::exception& e) {
      refused = true;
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
  return refused && !only.empty() ? kInvalid : kOk;
}

const CommandRegistration registration({"plugins", "vita plugins [NAME] [--json] [--path DIR ...]", kPluginsHelp,
                                        &cmd_plugins});

}  // namespace
}  // namespace vita::cli
