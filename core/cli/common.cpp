#include "common.hpp"

#include <unistd.h>

#include <vita/core/plugin_registry.hpp>
#include <vita/core/runtime.hpp>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <iostream>

namespace vita::cli {

namespace {
std::vector<Command>& registry() {
  static std::vector<Command> list;
  return list;
}
}  // namespace

const std::vector<Command>& commands() { return registry(); }

CommandRegistration::CommandRegistration(Command command) { registry().push_back(command); }

namespace {
// A node abandoned at its stop deadline may still run: returning from main would destroy
// static objects (its plugin's too) under it, so the process ends without that.
int end_process(int code) {
  if (core::running_node_threads() == 0) return code;
  std::cout << std::flush;
  std::cerr << std::flush;
  std::fflush(nullptr);
  std::_Exit(code);
}
}  // namespace

int run_command(const Command& command, const Args& args) {
  if (!command.runs_pipelines) core::unblock_stop_signals();
  if (wants_help(args)) {
    std::cout << command.help;
    return kOk;
  }
  try {
    return end_process(command.run(args));
  } catch (const core::Interrupted& e) {
    return end_process(interrupted(e));
  } catch (const std::exception& e) {
    std::cerr << "vita: " << e.what() << "\n";
    return end_process(kInvalid);
  }
}

bool wants_help(const Args& args) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h") return true;
  return false;
}

int usage_error(const std::string& message, const char* help) {
  std::cerr << "vita: " << message << "\n\n" << help;
  return kUsage;
}

void print_errors(const core::Diagnostics& errors) {
  for (const auto& d : errors) std::cerr << d.str() << "\n";
}

core::Diagnostics Checked::all_errors() const {
  core::Diagnostics all = loaded.errors;
  all.insert(all.end(), validated.errors.begin(), validated.errors.end());
  return all;
}

Checked check(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  Checked c;
  c.loaded = core::load_pipeline(file, overrides);
  core::PluginRegistry registry(c.loaded.spec.plugin_paths);
  c.validated = core::validate(c.loaded.spec, registry);
  return c;
}

std::string toml_string(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

ScratchDir::ScratchDir(const std::string& prefix)
    : path(std::filesystem::temp_directory_path() / (prefix + "-" + std::to_string(::getpid()))) {
  std::filesystem::create_directories(path);
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
}

int interrupted(const core::Interrupted& e) {
  std::cerr << "vita: " << e.what() << "\n";
  return e.exit_code();
}

int interrupted_so_far() {
  const int sig = core::take_stop_signal();
  return sig ? interrupted(core::Interrupted(sig)) : -1;
}

std::string describe_abandoned(const std::vector<std::string>& nodes, int stop_deadline_ms) {
  std::string names;
  for (const auto& n : nodes) names += (names.empty() ? "" : ", ") + ("node '" + n + "'");
  return names + " did not stop within stop_deadline_ms (" + std::to_string(stop_deadline_ms) + " ms) and " +
         (nodes.size() == 1 ? "was" : "were") + " abandoned";
}

int run_generated_pipeline(const std::filesystem::path& file, const std::string& failure_prefix) {
  Checked c = check(file, {});
  if (!c.ok()) {
    print_errors(c.all_errors());
    return kInvalid;
  }
  return run_checked_pipeline(std::move(c), failure_prefix);
}

int run_checked_pipeline(Checked c, const std::string& failure_prefix, const RunJudge& judge) {
  if (const int code = interrupted_so_far(); code >= 0) return code;
  const int stop_deadline_ms = c.loaded.spec.stop_deadline_ms;
  core::RuntimeOptions options;
  options.handle_signals = true;
  core::Runtime runtime(std::move(c.loaded.spec), std::move(c.validated), options);
  try {
    runtime.start();
  } catch (const core::Interrupted& e) {
    return interrupted(e);
  } catch (const std::exception& e) {
    if (judge)
      if (const auto code = judge(runtime, core::RunOutcome::node_failed, e.what())) return *code;
    std::cerr << failure_prefix << ": " << e.what() << "\n";
    return kInvalid;
  }
  const core::RunOutcome outcome = runtime.wait();
  runtime.stop();  // what the nodes write (a recorder's file, a speaker's WAV) is complete now
  if (runtime.abandoned_threads()) {
    // Its output may be incomplete: what it writes is finished in stop().
    std::cerr << failure_prefix << ": " << describe_abandoned(runtime.abandoned_nodes(), stop_deadline_ms) << "\n";
    return kInvalid;
  }
  if (outcome == core::RunOutcome::signal) {
    const int sig = core::take_stop_signal();
    std::cerr << failure_prefix << ": stopped by " << core::signal_name(sig) << "\n";
    return 128 + sig;
  }
  if (judge)
    if (const auto code = judge(runtime, outcome, "")) return *code;
  if (outcome != core::RunOutcome::tree_success) {
    std::cerr << failure_prefix << ": " << runtime.stop_reason() << "\n";
    return kInvalid;
  }
  return kOk;
}

bool parse_int(const std::string& text, long long& out) {
  const auto r = std::from_chars(text.data(), text.data() + text.size(), out);
  return !text.empty() && r.ec == std::errc() && r.ptr == text.data() + text.size();
}

std::vector<std::filesystem::path> find_session_records(const std::vector<std::filesystem::path>& roots) {
  namespace fs = std::filesystem;
  auto is_record = [](const fs::path& dir) {
    std::error_code ec;
    return fs::is_regular_file(dir / "session.json", ec) && fs::is_regular_file(dir / "turns.jsonl", ec);
  };
  std::vector<fs::path> found;
  for (const auto& root : roots) {
    if (is_record(root)) found.push_back(root);
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
      if (it->is_directory(ec) && is_record(it->path())) found.push_back(it->path());
  }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end()), found.end());
  return found;
}

}  // namespace vita::cli
