// What the `vita` commands share, the core's own (core/cli/) and the vita-<command> tools
// (tools/): registration, running one command, usage errors, and loading + validating a
// pipeline file with all its diagnostics.
#pragma once

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/runtime.hpp>
#include <vita/core/signals.hpp>
#include <vita/core/validator.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vita::cli {

// Exit codes shared by every command (the full list is in `vita --help`).
inline constexpr int kOk = 0;
inline constexpr int kInvalid = 1;  // the pipeline file (or a plugin it names) was refused
inline constexpr int kUsage = 2;

using Args = std::vector<std::string>;

struct Command {
  const char* name;
  const char* synopsis;  // one usage line for `vita --help`
  const char* help;      // the full `vita NAME --help` text
  int (*run)(const Args& args);
  // Runs pipelines: SIGINT, SIGTERM and SIGHUP stay blocked from the first instant of main
  // and stop it cleanly (core/signals.hpp); other commands keep the signals' default actions.
  bool runs_pipelines = false;
};

// Each command's source file registers itself with a static CommandRegistration, so a new
// command is a new file (they are compiled into the executable, so none is dropped). `vita`
// registers its own commands; each vita-<command> tool registers the one it runs.
const std::vector<Command>& commands();
struct CommandRegistration {
  explicit CommandRegistration(Command command);
};

// Runs a registered command on its arguments as `vita` always has: its --help, its signals
// (Command::runs_pipelines), "vita: WHAT" and exit 1 for an exception it lets out, and 128+N
// for a stop signal that came first. Returns the exit code, or ends the process with it when
// a node abandoned at its stop deadline still runs.
int run_command(const Command& command, const Args& args);

bool wants_help(const Args& args);
int usage_error(const std::string& message, const char* help);
void print_errors(const core::Diagnostics& errors);

struct Checked {
  core::LoadResult loaded;
  core::ValidationResult validated;
  bool ok() const { return loaded.ok() && validated.ok(); }
  core::Diagnostics all_errors() const;
};

// A whole decimal integer ("12", "-3"); false for anything else, including "12x" and "".
bool parse_int(const std::string& text, long long& out);

// A TOML basic string: quoted, with quotes, backslashes and line ends escaped (for pipeline
// files that commands write).
std::string toml_string(const std::string& text);

// A fresh directory under the system's temporary directory, removed with everything in it
// when the object goes.
struct ScratchDir {
  explicit ScratchDir(const std::string& prefix);
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  std::filesystem::path path;
};

// What a command that runs pipelines says and returns when a stop signal came before its
// pipeline ran (while loading, validating or starting it): 128 + the signal, nothing ran.
int interrupted(const core::Interrupted& e);
// The same for a stop signal taken so far, if any (after loading and validating); -1 if none.
int interrupted_so_far();
// "node 'a', node 'b' did not stop within ...": what the runtime abandoned, for a message.
std::string describe_abandoned(const std::vector<std::string>& nodes, int stop_deadline_ms);

// Runs a pipeline file a command wrote (vita say, vita transcribe) until its tree finishes and
// every node has stopped. kOk on the tree's success; otherwise prints why, after
// `failure_prefix` (e.g. "vita say: synthesis failed"), and returns kInvalid.
int run_generated_pipeline(const std::filesystem::path& file, const std::string& failure_prefix);

// How a command judges how its pipeline ended, after every node has stopped (none abandoned,
// no stop signal), or why it did not start (`start_error`, then not empty): an exit code,
// having said why if it is not kOk, or nullopt for run_generated_pipeline's own rule (kOk on
// the tree's success, else kInvalid and the reason).
using RunJudge = std::function<std::optional<int>(const core::Runtime& runtime, core::RunOutcome outcome,
                                                  const std::string& start_error)>;
// run_generated_pipeline for a file that has been checked and passed (`checked.ok()`).
int run_checked_pipeline(Checked checked, const std::string& failure_prefix, const RunJudge& judge = {});

// Loads and validates; structural errors and contract errors are reported together.
Checked check(const std::filesystem::path& file, const std::vector<std::string>& overrides);

// The session records (directories holding session.json and turns.jsonl, as utility.session
// writes them) that are, or lie below, the given directories; sorted by path, each once.
std::vector<std::filesystem::path> find_session_records(const std::vector<std::filesystem::path>& roots);

}  // namespace vita::cli
