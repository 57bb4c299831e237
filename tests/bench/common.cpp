#include "bench.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <vita/message.hpp>

#include <sched.h>
#include <unistd.h>

namespace vita_bench {

std::size_t nearest_rank_index(std::size_t n, double p) {
  // Nearest rank: the smallest value with at least p of the samples at or below it.
  const auto k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(n)));
  return std::clamp<std::size_t>(k, 1, n) - 1;
}

Stats summarize(std::vector<double>& values) {
  Stats s;
  s.n = values.size();
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  auto rank = [&](double p) { return values[nearest_rank_index(values.size(), p)]; };
  s.p50 = rank(0.50);
  s.p90 = rank(0.90);
  s.p99 = rank(0.99);
  s.p999 = rank(0.999);
  s.min = values.front();
  s.max = values.back();
  s.mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  return s;
}

nlohmann::json to_json(const Stats& s) {
  auto r = [](double v) { return std::round(v * 10.0) / 10.0; };
  return {{"n", s.n},           {"p50_us", r(s.p50)},    {"p90_us", r(s.p90)},
          {"p99_us", r(s.p99)}, {"p99_9_us", r(s.p999)}, {"min_us", r(s.min)},
          {"max_us", r(s.max)}, {"mean_us", r(s.mean)}};
}

ScratchDir::ScratchDir() {
  std::string tmpl = (fs::temp_directory_path() / "vita-bench-XXXXXX").string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a scratch directory in " + tmpl);
  path_ = tmpl;
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

fs::path ScratchDir::write(const std::string& name, const std::string& text) const {
  fs::path p = path_ / name;
  std::ofstream out(p, std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + p.string());
  return p;
}

std::unique_ptr<vita::core::Runtime> make_runtime(const fs::path& file, const std::vector<std::string>& overrides) {
  auto loaded = vita::core::load_pipeline(file, overrides);
  auto fail = [&](const vita::core::Diagnostics& errors) {
    std::string text = "pipeline " + file.string() + " was refused:";
    for (const auto& e : errors) text += "\n  " + e.str();
    throw std::runtime_error(text);
  };
  if (!loaded.ok()) fail(loaded.errors);
  vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
  auto validated = vita::core::validate(loaded.spec, registry);
  if (!validated.ok()) fail(validated.errors);
  return std::make_unique<vita::core::Runtime>(std::move(loaded.spec), std::move(validated));
}

std::string pipeline_header(const std::string& name, const std::string& transport, const fs::path& plugin_dir,
                            const std::string& extra) {
  return "[pipeline]\nname = \"" + name + "\"\ntransport = \"" + transport + "\"\nplugin_paths = [\"" +
         plugin_dir.string() + "\"]\nlog_level = \"warn\"\n" + extra + "\n";
}

SinkRecord read_sink(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("bench.sink wrote no " + file.string());
  SinkRecord r;
  std::string key;
  in >> key >> r.first_rx_ns >> key >> r.received;
  for (long long ns; in >> ns;) r.latencies_us.push_back(static_cast<double>(ns) / 1000.0);
  return r;
}

struct CpuLoad::Impl {
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
};

CpuLoad::CpuLoad(int threads) : impl_(std::make_unique<Impl>()), threads_(threads) {
  for (int i = 0; i < threads; ++i)
    impl_->threads.emplace_back([flag = &impl_->stop] {
      // Pure computation, no syscalls: the scheduler sees a CPU-bound competitor.
      volatile std::uint64_t x = 1;
      while (!flag->load(std::memory_order_relaxed))
        for (int k = 0; k < 10000; ++k) x = x * 6364136223846793005ULL + 1442695040888963407ULL;
    });
}

CpuLoad::~CpuLoad() {
  impl_->stop = true;
  for (auto& t : impl_->threads) t.join();
}

int online_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) return CPU_COUNT(&set);
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

ForeignLoad::ForeignLoad() : start_(take()) {}

ForeignLoad::Sample ForeignLoad::take() {
  Sample s;
  s.wall_s = static_cast<double>(vita::steady_now_ns()) / 1e9;
  {
    std::ifstream in("/proc/stat");
    std::string cpu;
    long long user = 0, nice = 0, system = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
    in >> cpu >> user >> nice >> system >> idle >> iowait >> irq >> softirq >> steal;
    s.busy = user + nice + system + irq + softirq;
    s.steal = steal;
  }
  {
    // Fields after the parenthesised command name: state is field 3, utime..cstime 14..17.
    std::ifstream in("/proc/self/stat");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::istringstream rest(text.substr(text.rfind(')') + 2));
    std::string field;
    for (int i = 3; i <= 13; ++i) rest >> field;
    long long utime = 0, stime = 0, cutime = 0, cstime = 0;
    rest >> utime >> stime >> cutime >> cstime;
    s.self = utime + stime + cutime + cstime;
  }
  return s;
}

nlohmann::json ForeignLoad::finish() const {
  const Sample end = take();
  const double hz = static_cast<double>(sysconf(_SC_CLK_TCK));
  const double wall = std::max(1e-3, end.wall_s - start_.wall_s);
  const double other = static_cast<double>((end.busy - start_.busy) - (end.self - start_.self)) / hz / wall;
  const double steal = static_cast<double>(end.steal - start_.steal) / hz / wall;
  auto r = [](double v) { return std::round(std::max(0.0, v) * 100.0) / 100.0; };
  return {{"other_processes_cores", r(other)}, {"steal_cores", r(steal)}, {"seconds", r(wall)}};
}

double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) / 1e3;
}

}  // namespace vita_bench
