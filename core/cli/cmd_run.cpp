// `vita run`
#include "common.hpp"

#include <vita/core/runtime.hpp>

#include <fstream>
#include <iostream>

namespace vita::cli {
namespace {

using namespace vita::core;
namespace fs = std::filesystem;

const char* kRunHelp =
    R"(vita run FILE [--robot NAME] [--coachee ID] [--week N] [--records DIR] [--models DIR] [--set KEY=VALUE ...] [--log-level LEVEL]

Validates FILE (refusing to start if it has errors), starts every node, ticks the behaviour
tree and runs until the tree finishes, a node asks to stop, a node fails (with
on_failure = "stop") or SIGINT, SIGTERM or SIGHUP arrives; then stops the nodes in order,
and says why it stopped unless the tree succeeded. A session prints where its record is and
how it ended (a signal is named in its end_detail). A signal that comes before the pipeline
has started (while it loads, validates or starts) ends vita at once, with 128 + its number.
A closed stdout is not fatal: the console robot asks the pipeline to stop ("stdout closed").

  --set NODE.PARAM=VALUE       override a node parameter (VALUE read as TOML, else a string)
  --set pipeline.KEY=VALUE     override a [pipeline] key, e.g. pipeline.tick_hz=20
  --set blackboard.KEY=VALUE   set an initial blackboard value
  --robot NAME                 the robot an include names as {robot} (configs/robots/NAME.toml
                               for the shipped pipelines): the same as --set pipeline.robot=NAME
  --coachee ID                 the same as --set blackboard.coachee="ID"
  --week N                     the same as --set blackboard.week=N
  --records DIR                where session records go (default ./records): the same as
                               --set pipeline.records=DIR
  --models DIR                 where per-coachee models go (default ./models): the same as
                               --set pipeline.models=DIR
  --log-level LEVEL            trace|debug|info|warn|error|off for every logger

Exit codes: 0 success (a signal mid-run included), 1 invalid pipeline or start refused,
2 usage, 3 tree FAILURE, 4 node failure or a node abandoned at stop_deadline_ms,
128+N signal N before the pipeline started (SIGHUP 129, SIGINT 130, SIGTERM 143).
)";

// The session tree keeps its record's directory in the blackboard's `record_dir`
// (docs/session-protocol.md); the record says how the session ended, now that every node
// has stopped.
void print_session_record(const nlohmann::json& blackboard) {
  const auto dir = blackboard.find("record_dir");
  if (dir == blackboard.end() || !dir->is_string() || dir->get<std::string>().empty()) return;
  std::string ended = "not ended";
  std::ifstream in(fs::path(dir->get<std::string>()) / "session.json");
  const nlohmann::json meta = nlohmann::json::parse(in, nullptr, false);
  if (meta.is_object() && meta.contains("end_reason") && meta["end_reason"].is_string()) {
    ended = meta["end_reason"].get<std::string>();
    if (meta.contains("end_detail") && meta["end_detail"].is_string())
      ended += ": " + meta["end_detail"].get<std::string>();
  }
  std::cout << "session record: " << dir->get<std::string>() << " (" << ended << ")\n" << std::flush;
}

int cmd_run(const Args& args) {
  std::string file, log_level;
  std::vector<std::string> overrides;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--set" || a == "--log-level") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRunHelp);
      (a == "--set" ? overrides.emplace_back() : log_level) = args[++i];
    } else if (a == "--robot" || a == "--coachee" || a == "--week" || a == "--records" || a == "--models") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRunHelp);
      const std::string& v = args[++i];
      if (a == "--week" && (v.empty() || v.find_first_not_of("0123456789") != std::string::npos))
        return usage_error("--week takes a week number, got '" + v + "'", kRunHelp);
      // The robot, the coachee id and the directories are strings whatever they look like, so
      // they are quoted as TOML.
      std::string quoted;
      for (char ch : v) quoted += (ch == '"' || ch == '\\') ? std::string("\\") + ch : std::string(1, ch);
      quoted = "\"" + quoted + "\"";
      if (a == "--week") overrides.push_back("blackboard.week=" + v);
      else if (a == "--coachee") overrides.push_back("blackboard.coachee=" + quoted);
      else overrides.push_back("pipeline." + a.substr(2) + "=" + quoted);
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
  if (const int code = interrupted_so_far(); code >= 0) return code;
  if (!log_level.empty())
    for (auto& n : c.loaded.spec.nodes) n.log_level = log_level;
  const int stop_deadline_ms = c.loaded.spec.stop_deadline_ms;
  RuntimeOptions options;
  options.handle_signals = true;
  Runtime runtime(std::move(c.loaded.spec), std::move(c.validated), options);
  try {
    runtime.start();
  } catch (const Interrupted& e) {
    return interrupted(e);
  } catch (const std::exception& e) {
    std::cerr << "vita: could not start " << file << ":\n" << e.what() << "\n";
    return kInvalid;
  }
  const RunOutcome outcome = runtime.wait();
  int code = exit_code(outcome);
  for (const auto& state : runtime.node_states())
    if (state.failed && code == kOk) code = exit_code(RunOutcome::node_failed);
  if (runtime.abandoned_threads()) {
    // Its thread keeps what it uses; main ends the process without unwinding statics.
    std::cerr << "vita: " << describe_abandoned(runtime.abandoned_nodes(), stop_deadline_ms) << "\n";
    code = exit_code(RunOutcome::node_failed);
  }
  if (outcome != RunOutcome::tree_success || code != kOk)
    std::cerr << "vita: " << to_string(outcome) << ": " << runtime.stop_reason() << "\n";
  print_session_record(runtime.final_blackboard());
  return code;
}

const CommandRegistration registration({"run",
                                        "vita run FILE [--robot NAME] [--coachee ID] [--week N] [--records DIR] "
                                        "[--models DIR] [--set KEY=VALUE ...] [--log-level LEVEL]",
                                        kRunHelp, &cmd_run, true});

}  // namespace
}  // namespace vita::cli
