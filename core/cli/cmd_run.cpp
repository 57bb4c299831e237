// `vita run`
#include "common.hpp"

#include <vita/core/runtime.hpp>

#include <cstdio>
#include <cstdlib>
#include <iostream>

namespace vita::cli {
namespace {

using namespace vita::core;

const char* kRunHelp = R"(vita run FILE [--coachee ID] [--week N] [--set KEY=VALUE ...] [--log-level LEVEL]

Validates FILE (refusing to start if it has errors), starts every node, ticks the behaviour
tree and runs until the tree finishes, a node asks to stop, a node fails (with
on_failure = "stop") or SIGINT/SIGTERM arrives; then stops the nodes in order.

  --set NODE.PARAM=VALUE       override a node parameter (VALUE read as TOML, else a string)
  --set pipeline.KEY=VALUE     override a [pipeline] key, e.g. pipeline.tick_hz=20
  --set blackboard.KEY=VALUE   set an initial blackboard value
  --coachee ID                 the same as --set blackboard.coachee="ID"
  --week N                     the same as --set blackboard.week=N
  --log-level LEVEL            trace|debug|info|warn|error|off for every logger

Exit codes: 0 success, 1 invalid pipeline or start refused, 2 usage, 3 tree FAILURE,
4 node failure.
)";

int cmd_run(const Args& args) {
  std::string file, log_level;
  std::vector<std::string> overrides;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--set" || a == "--log-level") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRunHelp);
      (a == "--set" ? overrides.emplace_back() : log_level) = args[++i];
    } else if (a == "--coachee" || a == "--week") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRunHelp);
      const std::string& v = args[++i];
      if (a == "--week" && (v.empty() || v.find_first_not_of("0123456789") != std::string::npos))
        return usage_error("--week takes a week number, got '" + v + "'", kRunHelp);
      // The coachee id is a string whatever it looks like, so it is quoted as TOML.
      std::string quoted;
      for (char ch : v) quoted += (ch == '"' || ch == '\\') ? std::string("\\") + ch : std::string(1, ch);
      overrides.push_back(a == "--week" ? "blackboard.week=" + v : "blackboard.coachee=\"" + quoted + "\"");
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
    print_errors(c.all_errors());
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

const CommandRegistration registration({"run", "vita run FILE [--coachee ID] [--week N] [--set KEY=VALUE ...] [--log-level LEVEL]", kRunHelp, &cmd_run});

}  // namespace
}  // namespace vita::cli
