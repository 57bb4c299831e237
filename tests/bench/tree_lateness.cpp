// Behaviour-tree tick lateness with every other core busy. The tree is a single Wait leaf
// longer than the measurement, so it ticks at tick_hz until the host asks the runtime to
// stop; Runtime::tick_lateness_us() then holds one value per tick.
#include "bench.hpp"

#include <cstdio>
#include <thread>

namespace vita_bench {

nlohmann::json run_tree_lateness(const Settings& settings) {
  const auto duration = std::chrono::seconds(settings.quick ? 3 : 30);
  const int load_threads = std::max(1, online_cpus() - 1);
  std::printf("\n== 2. Behaviour-tree tick lateness, %lld s per rate, %d busy-loop thread(s) (microseconds) ==\n",
              static_cast<long long>(duration.count()), load_threads);
  std::printf("%-8s %7s | %9s %9s %9s %9s\n", "tick_hz", "ticks", "p50", "p99", "max", "mean");
  std::fflush(stdout);

  nlohmann::json results = nlohmann::json::array();
  for (const double hz : {10.0, 100.0}) {
    ScratchDir scratch;
    const long long wait_ms = (std::chrono::duration_cast<std::chrono::milliseconds>(duration).count()) + 600000;
    const auto file = scratch.write(
        "tree.toml", pipeline_header("bench-tree", "inproc", settings.plugin_dir, "tick_hz = " + std::to_string(hz)) +
                         "[tree]\nroot = \"main\"\n[tree.nodes.main]\ntype = \"Wait\"\nms = " +
                         std::to_string(wait_ms) + "\n");
    auto runtime = make_runtime(file);
    std::vector<double> lateness;
    {
      CpuLoad load(load_threads);
      runtime->start();
      std::this_thread::sleep_for(duration);
      runtime->request_stop("benchmark duration elapsed");
      runtime->wait();
      lateness = runtime->tick_lateness_us();
    }
    runtime.reset();
    Stats s = summarize(lateness);
    std::printf("%-8.0f %7zu | %9.1f %9.1f %9.1f %9.1f\n", hz, s.n, s.p50, s.p99, s.max, s.mean);
    std::fflush(stdout);
    nlohmann::json entry = to_json(s);
    entry["tick_hz"] = hz;
    entry["duration_s"] = duration.count();
    entry["load_threads"] = load_threads;
    results.push_back(std::move(entry));
  }
  return results;
}

}  // namespace vita_bench
