// Shared pieces of vita_bench: statistics, scratch directories, running a pipeline file
// through the real loader, validator and runtime, and the per-benchmark entry points.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/core/runtime.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace vita_bench {

namespace fs = std::filesystem;

struct Stats {
  std::size_t n = 0;
  double p50 = 0, p90 = 0, p99 = 0, p999 = 0, min = 0, max = 0, mean = 0;
};
// Where the nearest-rank p-quantile of n sorted values lies (0-based; n > 0).
std::size_t nearest_rank_index(std::size_t n, double p);
// Nearest-rank percentiles of `values` (sorted in place).
Stats summarize(std::vector<double>& values);
// CPU time of the calling thread (CLOCK_THREAD_CPUTIME_ID), microseconds: the work itself,
// which time-sharing with other processes does not inflate.
double thread_cpu_us();
nlohmann::json to_json(const Stats& s);

class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const fs::path& path() const { return path_; }
  fs::path write(const std::string& name, const std::string& text) const;

 private:
  fs::path path_;
};

// Loads and validates a pipeline file; throws std::runtime_error listing every diagnostic.
// `overrides` are --set style "node.param=value" strings.
std::unique_ptr<vita::core::Runtime> make_runtime(const fs::path& file, const std::vector<std::string>& overrides = {});

std::string pipeline_header(const std::string& name, const std::string& transport, const fs::path& plugin_dir,
                            const std::string& extra = "");

// What bench.sink wrote in stop().
struct SinkRecord {
  std::int64_t first_rx_ns = 0;
  long long received = 0;
  std::vector<double> latencies_us;
};
SinkRecord read_sink(const fs::path& file);

// Keeps every other core busy for its lifetime (threads spinning on their own cache line).
class CpuLoad {
 public:
  explicit CpuLoad(int threads);
  ~CpuLoad();
  CpuLoad(const CpuLoad&) = delete;
  CpuLoad& operator=(const CpuLoad&) = delete;
  int threads() const { return threads_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int threads_;
};

int online_cpus();

// CPU time used on the whole machine by other processes (and steal time, on a VM) while a
// section ran, so that figures taken on a shared machine say how shared it was.
class ForeignLoad {
 public:
  ForeignLoad();
  // Average cores busy with other processes, and stolen by the hypervisor, since construction.
  nlohmann::json finish() const;

 private:
  struct Sample {
    double wall_s = 0;
    long long busy = 0, steal = 0, self = 0;  // clock ticks
  };
  static Sample take();
  Sample start_;
};

struct Settings {
  bool quick = false;
  fs::path plugin_dir;
  fs::path self_exe;
  std::vector<std::string> transports{"inproc", "ipc", "tcp"};
  // Bus benchmark: 64 B samples per round and rounds per case (0: the defaults). The p99 of a
  // case rests on its slowest 1%, so a tighter p99 needs more samples, not a quieter run.
  int bus_samples = 0;
  int bus_rounds = 0;
};

// Each returns its section of bench.json and prints its table as it goes.
nlohmann::json run_bus_latency(const Settings& settings);
nlohmann::json run_tree_lateness(const Settings& settings);
nlohmann::json run_cold_start(const Settings& settings);
nlohmann::json run_face_expression(const Settings& settings);
nlohmann::json run_face_chain(const Settings& settings);
nlohmann::json run_conv_kernels(const Settings& settings);
nlohmann::json run_face_action(const Settings& settings);
nlohmann::json run_audio_dsp(const Settings& settings);
nlohmann::json run_tts(const Settings& settings);
nlohmann::json run_stt(const Settings& settings);
nlohmann::json run_turn_latency(const Settings& settings);
nlohmann::json run_robot_http(const Settings& settings);
nlohmann::json run_seqnn_inference(const Settings& settings);

// The hidden child mode of the cold-start benchmark: one measured start in this process.
int cold_start_child(const fs::path& pipeline, const fs::path& sink_file, const fs::path& result_file,
                     std::int64_t spawned_ns);

}  // namespace vita_bench
