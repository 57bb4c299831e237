// Cold start: from before load_pipeline() to the first message reaching the sink of a
// pipeline of ten nodes, each from its own plugin library (bench.source -> bench.relay0..7
// -> bench.sink). Every repetition runs in a fresh process (this binary re-executed with a
// hidden flag), so each one pays for dlopen, relocation and static initialisation again;
// only the page cache is warm after the first.
#include "bench.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>
#include <vita/message.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <spawn.h>
#include <sys/wait.h>

extern char** environ;

namespace vita_bench {

namespace {

constexpr int kRelays = 8;

std::string cold_pipeline(const fs::path& plugin_dir, const fs::path& sink_file) {
  std::ostringstream p;
  p << pipeline_header("bench-cold-start", "inproc", plugin_dir);
  // A 1 Hz timer: only the message published from start() is expected before the stop.
  p << "[[node]]\nid = \"src\"\nplugin = \"bench.source\"\n"
       "params = { rate_hz = 1.0, payload_bytes = 64, publish_at_start = true }\n\n";
  std::string upstream = "src/out";
  for (int i = 0; i < kRelays; ++i) {
    p << "[[node]]\nid = \"relay" << i << "\"\nplugin = \"bench.relay" << i << "\"\ninputs = { in = \"" << upstream
      << "\" }\n\n";
    upstream = "relay" + std::to_string(i) + "/out";
  }
  p << "[[node]]\nid = \"sink\"\nplugin = \"bench.sink\"\nparams = { count = 1, out_file = \"" << sink_file.string()
    << "\" }\ninputs = { in = \"" << upstream << "\" }\n";
  return p.str();
}

double ms(std::int64_t ns) { return static_cast<double>(ns) / 1e6; }

nlohmann::json spawn_child(const Settings& settings, const fs::path& pipeline, const fs::path& sink_file,
                           const fs::path& result_file) {
  const std::int64_t spawned = vita::steady_now_ns();
  std::vector<std::string> args{settings.self_exe.string(), "--cold-child",       pipeline.string(),
                                sink_file.string(),         result_file.string(), std::to_string(spawned)};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (int err = posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ); err != 0)
    throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(err));
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) throw std::runtime_error("waitpid failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("cold-start child failed (status " + std::to_string(status) + ")");
  std::ifstream in(result_file);
  return nlohmann::json::parse(in);
}

}  // namespace

int cold_start_child(const fs::path& pipeline, const fs::path& sink_file, const fs::path& result_file,
                     std::int64_t spawned_ns) {
  const std::int64_t t0 = vita::steady_now_ns();
  auto loaded = vita::core::load_pipeline(pipeline);
  const std::int64_t t_loaded = vita::steady_now_ns();
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::fprintf(stderr, "%s\n", e.str().c_str());
    return 1;
  }
  vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
  auto validated = vita::core::validate(loaded.spec, registry);
  const std::int64_t t_validated = vita::steady_now_ns();
  if (!validated.ok()) {
    for (const auto& e : validated.errors) std::fprintf(stderr, "%s\n", e.str().c_str());
    return 1;
  }
  const std::size_t nodes = loaded.spec.nodes.size();
  vita::core::Runtime runtime(std::move(loaded.spec), std::move(validated));
  runtime.start();
  const std::int64_t t_started = vita::steady_now_ns();
  runtime.wait();
  const std::int64_t t_stopped = vita::steady_now_ns();
  const auto sink = read_sink(sink_file);
  if (sink.received < 1) {
    std::fprintf(stderr, "the sink received nothing\n");
    return 1;
  }
  nlohmann::json r = {{"nodes", nodes},
                      {"exec_to_load_ms", ms(t0 - spawned_ns)},
                      {"load_pipeline_ms", ms(t_loaded - t0)},
                      {"validate_ms", ms(t_validated - t_loaded)},
                      {"runtime_start_ms", ms(t_started - t_validated)},
                      {"first_message_ms", ms(sink.first_rx_ns - t0)},
                      {"exec_to_first_message_ms", ms(sink.first_rx_ns - spawned_ns)},
                      {"stop_ms", ms(t_stopped - sink.first_rx_ns)}};
  std::ofstream(result_file) << r.dump() << '\n';
  return 0;
}

nlohmann::json run_cold_start(const Settings& settings) {
  const int reps = settings.quick ? 3 : 15;
  std::printf("\n== 3. Cold start, 10 nodes from 10 plugin libraries, %d fresh processes (milliseconds) ==\n", reps);
  std::fflush(stdout);
  const std::vector<std::string> phases{"exec_to_load_ms",  "load_pipeline_ms", "validate_ms",
                                        "runtime_start_ms", "first_message_ms", "exec_to_first_message_ms",
                                        "stop_ms"};
  std::map<std::string, std::vector<double>> values;
  nlohmann::json runs = nlohmann::json::array();
  for (int i = 0; i < reps; ++i) {
    ScratchDir scratch;
    const auto sink_file = scratch.path() / "sink.txt";
    const auto pipeline = scratch.write("cold.toml", cold_pipeline(settings.plugin_dir, sink_file));
    auto r = spawn_child(settings, pipeline, sink_file, scratch.path() / "result.json");
    for (const auto& p : phases) values[p].push_back(r.at(p).get<double>());
    runs.push_back(std::move(r));
  }
  std::printf("%-26s | %9s %9s %9s\n", "phase", "min", "median", "max");
  nlohmann::json summary;
  for (const auto& p : phases) {
    auto v = values[p];
    std::sort(v.begin(), v.end());
    const double median = v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2.0;
    std::printf("%-26s | %9.2f %9.2f %9.2f\n", p.c_str(), v.front(), median, v.back());
    auto r3 = [](double x) { return std::round(x * 1000.0) / 1000.0; };
    summary[p] = {{"min", r3(v.front())}, {"median", r3(median)}, {"max", r3(v.back())}};
  }
  std::printf("  first_message_ms: before load_pipeline() -> sink receives the first message (the goal)\n");
  std::fflush(stdout);
  return {{"repetitions", reps},   {"nodes", 10},        {"plugin_libraries", 10},
          {"transport", "inproc"}, {"summary", summary}, {"runs", runs}};
}

}  // namespace vita_bench
