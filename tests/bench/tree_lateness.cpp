// Behaviour-tree tick lateness with every other core busy. The tree is a single Wait leaf
// longer than the measurement, so it ticks at tick_hz until the host asks the runtime to
// stop; Runtime::tick_lateness_us() then holds one value per tick.
#include "bench.hpp"

#include <algorithm>
#include <cstdio>
#include <thread>

namespace vita_bench {

nlohmann::json run_tree_lateness(const Settings& settings) {
  const auto duration = std::chrono::seconds(settings.quick ? 3 : 30);
  // The unloaded baseline is for the analysis only (the goal is under load), so it is shorter.
  const auto baseline = std::chrono::seconds(10);
  const int load_threads = std::max(1, online_cpus() - 1);
  std::printf("\n== 2. Behaviour-tree tick lateness, %lld s per rate, %d busy-loop thread(s) (microseconds) ==\n",
              static_cast<long long>(duration.count()), load_threads);
  std::printf("%-8s %-9s %7s | %9s %9s %9s %9s\n", "tick_hz", "load", "ticks", "p50", "p99", "max", "mean");
  std::fflush(stdout);

  struct Run {
    double hz;
    int load;
    std::chrono::seconds seconds;
  };
  std::vector<Run> runs{{10.0, load_threads, duration}, {100.0, load_threads, duration}};
  if (!settings.quick) {
    runs.push_back({10.0, 0, baseline});
    runs.push_back({100.0, 0, baseline});
  }
  nlohmann::json results = nlohmann::json::array();
  for (const auto& run : runs) {
    ScratchDir scratch;
    const long long wait_ms = std::chrono::duration_cast<std::chrono::milliseconds>(run.seconds).count() + 600000;
    const auto file = scratch.write(
        "tree.toml",
        pipeline_header("bench-tree", "inproc", settings.plugin_dir, "tick_hz = " + std::to_string(run.hz)) +
            "[tree]\nroot = \"main\"\n[tree.nodes.main]\ntype = \"Wait\"\nms = " + std::to_string(wait_ms) + "\n");
    auto runtime = make_runtime(file);
    std::vector<double> lateness;
    {
      CpuLoad load(run.load);
      runtime->start();
      std::this_thread::sleep_for(run.seconds);
      runtime->request_stop("benchmark duration elapsed");
      runtime->wait();
      lateness = runtime->tick_lateness_us();
    }
    runtime.reset();
    Stats s = summarize(lateness);
    const std::string load_label = run.load ? std::to_string(run.load) + " busy" : "none";
    std::printf("%-8.0f %-9s %7zu | %9.1f %9.1f %9.1f %9.1f\n", run.hz, load_label.c_str(), s.n, s.p50, s.p99, s.max,
                s.mean);
    std::fflush(stdout);
    nlohmann::json entry = to_json(s);
    entry["tick_hz"] = run.hz;
    entry["duration_s"] = run.seconds.count();
    entry["load_threads"] = run.load;
    results.push_back(std::move(entry));
  }
  return results;
}

}  // namespace vita_bench
