// vita: run, check, list and draw VITA pipelines.
#include <vita/abi.hpp>
#include <vita/core/graph.hpp>
#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/runtime.hpp>
#include <vita/core/validator.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <vector>

namespace {

namespace fs = std::filesystem;
using namespace vita::core;

// Exit codes, also printed by `vita --help`.
constexpr int kOk = 0;
constexpr int kInvalid = 1;  // the pipeline file (or a plugin it names) was refused
constexpr int kUsage = 2;

const char* kMainHelp = R"(vita - run VITA coaching pipelines

Usage:
  vita run FILE [--set KEY=VALUE ...] [--log-level LEVEL]
  vita validate FILE... [--set KEY=VALUE ...]
  vita plugins [--json] [--path DIR ...]
  vita graph FILE [--svg OUT]
  vita COMMAND --help
  vita --version

Exit codes:
  0  success (run: the tree succeeded, a node or a signal stopped the pipeline cleanly)
  1  the pipeline file is invalid or a node could not be created, configured or started
  2  wrong command-line usage
  3  run: the behaviour tree finished with FAILURE
  4  run: a node failed (on_failure = "stop") or did not stop within the deadline

Plugins are looked up in the pipeline's plugin_paths, then VITA_PLUGIN_PATH
(colon-separated), then the install directory next to this program.
)";

const char* kRunHelp = R"(vita run FILE [--set KEY=VALUE ...] [--log-level LEVEL]

Validates FILE (refusing to start if it has errors), starts every node, ticks the behaviour
tree and runs until the tree finishes, a node asks to stop, a node fails (with
on_failure = "stop") or SIGINT/SIGTERM arrives; then stops the nodes in order.

  --set NODE.PARAM=VALUE       override a node parameter (VALUE read as TOML, else a string)
  --set pipeline.KEY=VALUE     override a [pipeline] key, e.g. pipeline.tick_hz=20
  --set blackboard.KEY=VALUE   set an initial blackboard value
  --log-level LEVEL            trace|debug|info|warn|error|off for every logger

Exit codes: 0 success, 1 invalid pipeline or start refused, 2 usage, 3 tree FAILURE,
4 node failure.
)";

const char* kValidateHelp = R"(vita validate FILE... [--set KEY=VALUE ...]

Checks each pipeline file and the plugins it names without starting anything, and prints
every problem as FILE:LINE:COLUMN: error: KEY: MESSAGE. Prints "FILE: ok" for a good file.
--set overrides apply to every file, as with `vita run`.

Exit codes: 0 all files are valid, 1 at least one is not, 2 usage.
)";

const char* kPluginsHelp = R"(vita plugins [--json] [--path DIR ...]

Lists every plugin found on the search path with its kind, ports, services and parameters
(from its contract), and every library that was refused with the reason.

  --json       print a JSON array of contracts instead
  --path DIR   search DIR first (repeatable)

Exit codes: 0 listed (even if some libraries were refused), 2 usage.
)";

const char* kGraphHelp = R"(vita graph FILE [--svg OUT]

Prints the pipeline as a Graphviz DOT graph (nodes with their ports, data edges labelled
with message types, service calls dashed). With --svg, renders OUT with Graphviz's `dot`.

Exit codes: 0 written, 1 invalid pipeline or `dot` failed or is not installed, 2 usage.
)";

bool wants_help(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h") return true;
  return false;
}

int usage_error(const std::string& message, const char* help) {
  std::cerr << "vita: " << message << "\n\n" << help;
  return kUsage;
}

void print_errors(const Diagnostics& errors) {
  for (const auto& d : errors) std::cerr << d.str() << "\n";
}

struct Checked {
  LoadResult loaded;
  ValidationResult validated;
  bool ok() const { return loaded.ok() && validated.ok(); }
};

// Loads and validates; structural errors and contract errors are reported together.
Checked check(const fs::path& file, const std::vector<std::string>& overrides) {
  Checked c;
  c.loaded = load_pipeline(file, overrides);
  PluginRegistry registry(c.loaded.spec.plugin_paths);
  c.validated = validate(c.loaded.spec, registry);
  return c;
}

Diagnostics all_errors(const Checked& c) {
  Diagnostics all = c.loaded.errors;
  all.insert(all.end(), c.validated.errors.begin(), c.validated.errors.end());
  return all;
}

int cmd_run(const std::vector<std::string>& args) {
  if (wants_help(args)) {
    std::cout << kRunHelp;
    return kOk;
  }
  std::string file, log_level;
  std::vector<std::string> overrides;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--set" || a == "--log-level") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRunHelp);
      (a == "--set" ? overrides.emplace_back() : log_level) = args[++i];
    } else if (a.rfind("--set=", 0) == 0) {
      overrides.push_back(a.substr(6));
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kRunHelp);
    } else if (file.empty()) {
      file = a;
    } else {
      return usage_error("vita run takes one pipeline file, got also " + a, kRunHelp);
    }
  }
  if (file.empty()) return usage_error("vita run needs a pipeline file", kRunHelp);
  if (!log_level.empty()) overrides.push_back("pipeline.log_level=\"" + log_level + "\"");

  Checked c = check(file, overrides);
  if (!c.ok()) {
    print_errors(all_errors(c));
    std::cerr << "vita: " << file << " is invalid; nothing was started\n";
    return kInvalid;
  }
  if (!log_level.empty())
    for (auto& n : c.loaded.spec.nodes) n.log_level = log_level;
  RuntimeOptions options;
  options.handle_signals = true;
  Runtime runtime(std::move(c.loaded.spec), std::move(c.validated), options);
  try {
    runtime.start();
  } catch (const std::exception& e) {
    std::cerr << "vita: could not start " << file << ":\n" << e.what() << "\n";
    return kInvalid;
  }
  const RunOutcome outcome = runtime.wait();
  int code = exit_code(outcome);
  for (const auto& state : runtime.node_states())
    if (state.failed && code == kOk) code = exit_code(RunOutcome::node_failed);
  if (runtime.abandoned_threads()) {
    // A node is still inside its own code: unwinding would destroy what it uses.
    std::cerr << "vita: a node did not stop within stop_deadline_ms; exiting\n" << std::flush;
    std::fflush(nullptr);
    std::_Exit(exit_code(RunOutcome::node_failed));
  }
  if (code != kOk) std::cerr << "vita: " << to_string(outcome) << ": " << runtime.stop_reason() << "\n";
  return code;
}

int cmd_validate(const std::vector<std::string>& args) {
  if (wants_help(args)) {
    std::cout << kValidateHelp;
    return kOk;
  }
  std::vector<std::string> files, overrides;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--set") {
      if (i + 1 >= args.size()) return usage_error("--set needs a value", kValidateHelp);
      overrides.push_back(args[++i]);
    } else if (args[i].rfind("--", 0) == 0) {
      return usage_error("unknown option " + args[i], kValidateHelp);
    } else {
      files.push_back(args[i]);
    }
  }
  if (files.empty()) return usage_error("vita validate needs at least one file", kValidateHelp);
  int code = kOk;
  for (const auto& file : files) {
    Checked c = check(file, overrides);
    if (c.ok()) {
      std::cout << file << ": ok\n";
    } else {
      print_errors(all_errors(c));
      code = kInvalid;
    }
  }
  return code;
}

std::string describe_ports(const std::vector<vita::PortSpec>& ports, bool inputs) {
  std::string out;
  for (const auto& p : ports)
    out += "      " + p.name + " : " + p.type + (inputs && !p.required ? " (optional)" : "") +
           (p.doc.empty() ? "" : "  - " + p.doc) + "\n";
  return out;
}

int cmd_plugins(const std::vector<std::string>& args) {
  if (wants_help(args)) {
    std::cout << kPluginsHelp;
    return kOk;
  }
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
      for (const auto& s : c.offers) text << "    offers " << s.name << "(" << s.request_type << ") -> " << s.reply_type << "\n";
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

int cmd_graph(const std::vector<std::string>& args) {
  if (wants_help(args)) {
    std::cout << kGraphHelp;
    return kOk;
  }
  std::string file, svg;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--svg") {
      if (i + 1 >= args.size()) return usage_error("--svg needs an output file", kGraphHelp);
      svg = args[++i];
    } else if (args[i].rfind("--", 0) == 0) {
      return usage_error("unknown option " + args[i], kGraphHelp);
    } else if (file.empty()) {
      file = args[i];
    } else {
      return usage_error("vita graph takes one pipeline file", kGraphHelp);
    }
  }
  if (file.empty()) return usage_error("vita graph needs a pipeline file", kGraphHelp);
  Checked c = check(file, {});
  if (!c.loaded.ok()) {
    print_errors(c.loaded.errors);
    return kInvalid;
  }
  // Contract errors still allow a drawing (unresolved nodes are marked), so warn only.
  print_errors(c.validated.errors);
  const std::string dot = to_dot(c.loaded.spec, c.validated);
  if (svg.empty()) {
    std::cout << dot;
    return kOk;
  }
  FILE* pipe = popen(("dot -Tsvg -o '" + svg + "'").c_str(), "w");
  if (!pipe) {
    std::cerr << "vita: cannot run Graphviz 'dot'\n";
    return kInvalid;
  }
  std::fwrite(dot.data(), 1, dot.size(), pipe);
  const int status = pclose(pipe);
  if (status != 0) {
    std::cerr << "vita: 'dot' failed (is Graphviz installed? apt-get install graphviz)\n";
    return kInvalid;
  }
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    std::cerr << kMainHelp;
    return kUsage;
  }
  const std::string command = args.front();
  args.erase(args.begin());
  try {
    if (command == "run") return cmd_run(args);
    if (command == "validate") return cmd_validate(args);
    if (command == "plugins") return cmd_plugins(args);
    if (command == "graph") return cmd_graph(args);
    if (command == "--help" || command == "-h" || command == "help") {
      std::cout << kMainHelp;
      return kOk;
    }
    if (command == "--version") {
      std::cout << "vita " << VITA_SDK_VERSION << " (plugin ABI " << VITA_ABI_VERSION << ")\n";
      return kOk;
    }
  } catch (const std::exception& e) {
    std::cerr << "vita: " << e.what() << "\n";
    return kInvalid;
  }
  return usage_error("unknown command '" + command + "'", kMainHelp);
}
