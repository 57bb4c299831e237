// One hop through the VITA bus against raw cppzmq on the same transport, in the same run.
//
// Both sides use the same model: one sender thread at a mean rate, one receiver thread
// blocked in zmq::poll, a ZeroMQ context with one I/O thread, high-water marks of 1000, and
// the latency taken on the receiver as steady_clock now minus the timestamp the sender took
// immediately before handing the message over, at irregular intervals around the rate (see
// kJitter). The three modes run side by side and take turns message by message on one
// timeline (SendSchedule), in many short rounds, so that whatever the machine does hits all
// of them alike (see run_bus_latency).
#include "bench.hpp"
#include "plugins/source/send_schedule.hpp"

#include <vita/message.hpp>

#include <zmq.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <future>
#include <map>
#include <random>
#include <thread>

#include <sched.h>

namespace vita_bench {

namespace {

enum class Mode { bus, raw, raw_zero_copy };

const char* mode_name(Mode m) {
  switch (m) {
    case Mode::bus: return "bus";
    case Mode::raw: return "raw";
    case Mode::raw_zero_copy: return "raw_zero_copy";
  }
  return "?";
}

// The gaps between sends are irregular, drawn uniformly from [1 - kJitter, 1 + kJitter] times
// the mean (SendSchedule). On a fixed grid the sends keep one phase to the kernel's tick
// (4 ms at HZ=250, restarted when an idle CPU wakes) for a whole run: per-sample dumps showed
// runs, bus and raw alike, where 50 to 70% of the hops met the tick and took 35 to 45 µs
// instead of 20, and others where none did. One such run among sixty moved a pooled p99
// ratio from 1.0x to 1.7x. Irregular gaps give every message the same chance of meeting the
// tick, whichever mode sends it.
constexpr double kJitter = 0.5;

// Where one mode's sender sits on a round's shared timeline (SendSchedule's arguments).
struct Turn {
  std::int64_t start_ns;
  int sender;
  std::uint64_t seed;
};
constexpr int kModes = 3;
// From a round's start to its timeline's first slot: the bus pipeline loads its two plugins
// and connects in a few milliseconds.
constexpr std::chrono::milliseconds kRoundLead{100};

struct Case {
  bool one_cpu;  // every thread of the run confined to one CPU
  std::string transport;
  std::size_t bytes;
  double rate_hz;
  int warmup;
  int samples;  // per round
};

struct RawRun {
  std::vector<double> latencies;
  std::vector<double> send_us;  // building the frames and sending them, as publish() does
};

// Raw cppzmq: PUB in one thread, SUB in another, the payload copied into a zmq::message_t as
// ordinary code would (or, for raw_zero_copy, handed over by reference as the bus does).
RawRun run_raw(const Case& c, bool zero_copy, const Turn& turn, const fs::path& scratch) {
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::sndhwm, 1000);
  pub.set(zmq::sockopt::linger, 0);
  std::string endpoint;
  if (c.transport == "inproc") {
    endpoint = "inproc://raw-bench";
    pub.bind(endpoint);
  } else if (c.transport == "ipc") {
    endpoint = "ipc://" + (scratch / (zero_copy ? "raw-zero-copy.sock" : "raw.sock")).string();
    pub.bind(endpoint);
  } else {
    pub.bind("tcp://127.0.0.1:*");
    endpoint = pub.get(zmq::sockopt::last_endpoint);
  }
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::rcvhwm, 1000);
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::subscribe, "");
  sub.connect(endpoint);

  auto payload = std::make_shared<std::vector<std::byte>>(c.bytes, std::byte{0x5a});
  std::atomic<bool> done{false};
  std::vector<double> latencies;
  latencies.reserve(static_cast<std::size_t>(c.samples));
  std::vector<double> send_us;
  send_us.reserve(static_cast<std::size_t>(c.samples + c.warmup) * 2);

  // Sockets move to their threads; std::thread's start is the full barrier ZeroMQ asks for.
  std::thread receiver([&, s = std::move(sub)]() mutable {
    long long received = 0;
    zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
    while (!done.load()) {
      zmq::poll(&item, 1, std::chrono::milliseconds(100));
      while (true) {
        zmq::message_t stamp;
        if (!s.recv(stamp, zmq::recv_flags::dontwait)) break;
        zmq::message_t body;
        while (stamp.more() && s.recv(body, zmq::recv_flags::none) && body.more()) {
        }
        const std::int64_t now = vita::steady_now_ns();
        std::int64_t sent = 0;
        std::memcpy(&sent, stamp.data(), sizeof sent);
        if (++received <= c.warmup) continue;
        latencies.push_back(static_cast<double>(now - sent) / 1000.0);
        if (static_cast<int>(latencies.size()) >= c.samples) {
          done = true;
          break;
        }
      }
    }
  });
  std::thread sender([&, p = std::move(pub)]() mutable {
    SendSchedule schedule(turn.start_ns, std::chrono::nanoseconds(static_cast<long long>(1e9 / c.rate_hz)), kJitter,
                          kModes, turn.sender, turn.seed);
    while (!done.load()) {
      // The same clock and the same skipping of missed slots as bench.source.
      const std::int64_t at = schedule.next_after(vita::steady_now_ns());
      std::this_thread::sleep_until(std::chrono::steady_clock::time_point(std::chrono::nanoseconds(at)));
      const std::int64_t now = vita::steady_now_ns();
      zmq::message_t stamp(&now, sizeof now);
      zmq::message_t body;
      if (zero_copy) {
        auto* keep = new std::shared_ptr<std::vector<std::byte>>(payload);
        body = zmq::message_t(
            payload->data(), payload->size(),
            [](void*, void* hint) { delete static_cast<std::shared_ptr<std::vector<std::byte>>*>(hint); }, keep);
      } else {
        body = zmq::message_t(payload->data(), payload->size());
      }
      (void)p.send(stamp, zmq::send_flags::sndmore | zmq::send_flags::dontwait);
      (void)p.send(body, zmq::send_flags::dontwait);
      send_us.push_back(static_cast<double>(vita::steady_now_ns() - now) / 1000.0);
    }
  });
  sender.join();
  receiver.join();
  if (send_us.size() > static_cast<std::size_t>(c.warmup)) send_us.erase(send_us.begin(), send_us.begin() + c.warmup);
  return {std::move(latencies), std::move(send_us)};
}

struct BusRun {
  std::vector<double> latencies;
  std::vector<double> publish_us;
  std::uint64_t dropped = 0;
};

BusRun run_bus(const Case& c, const Settings& settings, const Turn& turn, const fs::path& scratch) {
  const auto out = scratch / "bus-sink.txt";
  const auto times = scratch / "bus-publish.txt";
  const auto file = scratch / "bus.toml";
  {
    std::ofstream toml(file, std::ios::trunc);
    toml << pipeline_header("bench-bus", c.transport, settings.plugin_dir) << "[[node]]\nid = \"src\"\n"
         << "plugin = \"bench.source\"\nparams = { rate_hz = " << c.rate_hz << ", jitter = " << kJitter
         << ", payload_bytes = " << c.bytes << ", schedule_start_ns = " << turn.start_ns
         << ", schedule_senders = " << kModes << ", schedule_sender = " << turn.sender
         << ", schedule_seed = " << turn.seed << ", publish_times_file = \"" << times.string()
         << "\" }\n\n[[node]]\nid = \"sink\"\nplugin = \"bench.sink\"\nparams = { warmup = " << c.warmup
         << ", count = " << c.samples << ", out_file = \"" << out.string()
         << "\" }\ninputs = { in = { from = \"src/out\", queue = 16 } }\n";
  }
  auto runtime = make_runtime(file);
  runtime->start();
  const auto outcome = runtime->wait();
  if (outcome != vita::core::RunOutcome::stop_requested)
    throw std::runtime_error(std::string("bus run ended with ") + std::string(vita::core::to_string(outcome)) + ": " +
                             runtime->stop_reason());
  BusRun r;
  for (const auto& s : runtime->input_stats()) r.dropped += s.dropped;
  r.latencies = read_sink(out).latencies_us;
  {
    std::ifstream in(times);
    long long n = 0;
    for (long long ns; in >> ns;)
      if (++n > c.warmup) r.publish_us.push_back(static_cast<double>(ns) / 1000.0);
  }
  runtime.reset();
  if (static_cast<int>(r.latencies.size()) != c.samples)
    throw std::runtime_error("bench.sink recorded " + std::to_string(r.latencies.size()) + " of " +
                             std::to_string(c.samples) + " samples");
  return r;
}

// Confines the calling thread, and so every thread it starts (node threads, ZeroMQ's I/O
// thread), to one CPU for its lifetime; restores the previous affinity after.
class OneCpu {
 public:
  explicit OneCpu(bool enable) : enabled_(enable) {
    if (!enabled_) return;
    CPU_ZERO(&saved_);
    sched_getaffinity(0, sizeof saved_, &saved_);
    cpu_set_t one;
    CPU_ZERO(&one);
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
      if (CPU_ISSET(cpu, &saved_)) {
        CPU_SET(cpu, &one);
        break;
      }
    sched_setaffinity(0, sizeof one, &one);
  }
  ~OneCpu() {
    if (enabled_) sched_setaffinity(0, sizeof saved_, &saved_);
  }
  OneCpu(const OneCpu&) = delete;
  OneCpu& operator=(const OneCpu&) = delete;

 private:
  bool enabled_;
  cpu_set_t saved_{};
};

// A 95% interval for quantile(bus, q) / quantile(raw, q), from a paired bootstrap over
// rounds: draw as many rounds as were run, with replacement, pool the bus and the raw samples
// of the drawn rounds, take the ratio; repeat. Resampling whole rounds rather than single
// samples keeps what the machine did during a round together (a p99 rests on the slowest 1%,
// and how many slow wake-ups a round meets drifts with the host), and drawing the same
// rounds for both keeps each pair that ran side by side. With a handful of rounds the
// interval is coarse; it says how much the pooled ratio could move in another run like this
// one. A fixed seed makes it a function of the samples.
std::pair<double, double> ratio_interval(const std::vector<std::vector<double>>& bus_rounds,
                                         const std::vector<std::vector<double>>& raw_rounds, double q) {
  const std::size_t rounds = std::min(bus_rounds.size(), raw_rounds.size());
  if (rounds == 0) return {0.0, 0.0};
  std::mt19937_64 rng(20261218);
  std::uniform_int_distribution<std::size_t> pick(0, rounds - 1);
  std::vector<std::size_t> drawn(rounds);
  std::vector<double> pooled;
  auto pooled_quantile = [&](const std::vector<std::vector<double>>& by_round) {
    pooled.clear();
    for (std::size_t r : drawn) pooled.insert(pooled.end(), by_round[r].begin(), by_round[r].end());
    if (pooled.empty()) return 0.0;
    const auto k = nearest_rank_index(pooled.size(), q);
    std::nth_element(pooled.begin(), pooled.begin() + static_cast<std::ptrdiff_t>(k), pooled.end());
    return pooled[k];
  };
  constexpr int kResamples = 1000;
  std::vector<double> ratios;
  ratios.reserve(kResamples);
  for (int i = 0; i < kResamples; ++i) {
    for (auto& r : drawn) r = pick(rng);
    const double bus = pooled_quantile(bus_rounds);
    const double raw = pooled_quantile(raw_rounds);
    if (raw > 0) ratios.push_back(bus / raw);
  }
  if (ratios.empty()) return {0.0, 0.0};
  std::sort(ratios.begin(), ratios.end());
  auto at = [&](double p) {
    return ratios[std::min(ratios.size() - 1, static_cast<std::size_t>(p * static_cast<double>(ratios.size())))];
  };
  return {at(0.025), at(0.975)};
}

std::string size_label(std::size_t bytes) {
  return bytes >= (1u << 20) ? std::to_string(bytes >> 20) + " MiB" : std::to_string(bytes) + " B";
}

}  // namespace

nlohmann::json run_bus_latency(const Settings& settings) {
  // Many short rounds, not a few long ones: each starts every mode's threads and sockets
  // afresh, and the per-round ratios show how far single runs scatter.
  const int rounds = settings.bus_rounds > 0 ? settings.bus_rounds : settings.quick ? 1 : 60;
  // 64 B: the p99 rests on the slowest 1% of samples and needs many of them (21,000 per mode
  // by default); 1 MiB hops are slower and far from the goal, and keep fewer (1,500).
  const int small_samples = settings.bus_samples > 0 ? settings.bus_samples : settings.quick ? 200 : 350;
  std::vector<Case> cases;
  // First as the scheduler places threads, then all on one CPU: on a small VM a wake-up on
  // an idle vCPU costs far more than the work, and the one-CPU runs show the work alone.
  for (const bool one_cpu : {false, true})
    for (const std::string& transport : settings.transports) {
      if (settings.quick) {
        cases.push_back({one_cpu, transport, 64, 500.0, 50, small_samples});
        cases.push_back({one_cpu, transport, 1u << 20, 200.0, 20, 60});
      } else {
        cases.push_back({one_cpu, transport, 64, 500.0, 50, small_samples});
        cases.push_back({one_cpu, transport, 1u << 20, 200.0, 20, 25});
      }
    }

  std::printf("\n== 1. One hop, bus vs raw cppzmq (one-way latency, microseconds) ==\n");
  std::printf("%-4s %-7s %-7s %6s | %9s %9s %7s | %9s %9s | %9s %9s | %7s %7s\n", "cpus", "transp", "payload", "msg/s",
              "bus p50", "bus p99", "pub p50", "raw p50", "raw p99", "rawzc p50", "rawzc p99", "x p50", "x p99");
  std::fflush(stdout);

  nlohmann::json results = nlohmann::json::array();
  for (const auto& c : cases) {
    ScratchDir scratch;
    OneCpu pinned(c.one_cpu);
    std::map<Mode, std::vector<std::vector<double>>> by_round;
    std::uint64_t bus_dropped = 0;
    std::vector<double> publish_us;
    std::map<Mode, std::vector<double>> raw_send_us;
    std::vector<double> round_ratio_p50, round_ratio_p99;
    for (int round = 0; round < rounds; ++round) {
      // The three modes run at once, each on its own threads, sockets and ZeroMQ context,
      // and take turns on one timeline: each block of three send slots is dealt to them in
      // a random order (SendSchedule), so no two hops overlap unless the machine stalls, and
      // a stall lands on every mode alike. The timeline starts once the bus pipeline has
      // had time to start; slots missed before then are skipped and the warm-up absorbs the
      // rest. Each round draws a new timeline.
      const std::int64_t start_ns = vita::steady_now_ns() + std::chrono::nanoseconds(kRoundLead).count();
      const auto seed = static_cast<std::uint64_t>(round + 1);
      auto raw = std::async(std::launch::async, [&] { return run_raw(c, false, {start_ns, 0, seed}, scratch.path()); });
      auto raw_zero_copy = std::async(std::launch::async, [&] {
        return run_raw(c, true, {start_ns, 1, seed}, scratch.path());
      });
      auto bus = run_bus(c, settings, {start_ns, 2, seed}, scratch.path());
      std::map<Mode, RawRun> raws;
      raws.emplace(Mode::raw, raw.get());
      raws.emplace(Mode::raw_zero_copy, raw_zero_copy.get());

      std::map<Mode, Stats> this_round;
      bus_dropped += bus.dropped;
      publish_us.insert(publish_us.end(), bus.publish_us.begin(), bus.publish_us.end());
      this_round[Mode::bus] = summarize(bus.latencies);
      by_round[Mode::bus].push_back(std::move(bus.latencies));
      for (auto& [m, r] : raws) {
        auto& sends = raw_send_us[m];
        sends.insert(sends.end(), r.send_us.begin(), r.send_us.end());
        this_round[m] = summarize(r.latencies);
        by_round[m].push_back(std::move(r.latencies));
      }
      round_ratio_p50.push_back(this_round[Mode::bus].p50 / this_round[Mode::raw].p50);
      round_ratio_p99.push_back(this_round[Mode::bus].p99 / this_round[Mode::raw].p99);
    }
    const auto interval50 = ratio_interval(by_round[Mode::bus], by_round[Mode::raw], 0.50);
    const auto interval99 = ratio_interval(by_round[Mode::bus], by_round[Mode::raw], 0.99);
    std::map<Mode, Stats> stats;
    for (const auto& [m, rounds_of_mode] : by_round) {
      std::vector<double> pooled;
      for (const auto& r : rounds_of_mode) pooled.insert(pooled.end(), r.begin(), r.end());
      stats[m] = summarize(pooled);
    }
    Stats publish = summarize(publish_us);
    const double x50 = stats[Mode::bus].p50 / stats[Mode::raw].p50;
    const double x99 = stats[Mode::bus].p99 / stats[Mode::raw].p99;
    std::printf("%-4s %-7s %-7s %6.0f | %9.1f %9.1f %7.1f | %9.1f %9.1f | %9.1f %9.1f | %6.2fx %6.2fx\n",
                c.one_cpu ? "1" : "all", c.transport.c_str(), size_label(c.bytes).c_str(), c.rate_hz,
                stats[Mode::bus].p50, stats[Mode::bus].p99, publish.p50, stats[Mode::raw].p50, stats[Mode::raw].p99,
                stats[Mode::raw_zero_copy].p50, stats[Mode::raw_zero_copy].p99, x50, x99);
    std::fflush(stdout);

    nlohmann::json entry = {{"cpus", c.one_cpu ? "one" : "all"},
                            {"transport", c.transport},
                            {"payload_bytes", c.bytes},
                            {"rate_hz", c.rate_hz},
                            {"warmup_messages", c.warmup},
                            {"rounds", rounds},
                            {"bus_dropped", bus_dropped},
                            {"ratio_bus_raw_p50", std::round(x50 * 1000.0) / 1000.0},
                            {"ratio_bus_raw_p99", std::round(x99 * 1000.0) / 1000.0},
                            {"ratio_bus_raw_zero_copy_p50",
                             std::round(stats[Mode::bus].p50 / stats[Mode::raw_zero_copy].p50 * 1000.0) / 1000.0},
                            {"ratio_bus_raw_zero_copy_p99",
                             std::round(stats[Mode::bus].p99 / stats[Mode::raw_zero_copy].p99 * 1000.0) / 1000.0}};
    auto rounded = [](const std::vector<double>& v) {
      nlohmann::json a = nlohmann::json::array();
      for (double x : v) a.push_back(std::round(x * 1000.0) / 1000.0);
      return a;
    };
    entry["ratio_bus_raw_p50_interval95"] = rounded({interval50.first, interval50.second});
    entry["ratio_bus_raw_p99_interval95"] = rounded({interval99.first, interval99.second});
    entry["round_ratios_p50"] = rounded(round_ratio_p50);
    entry["round_ratios_p99"] = rounded(round_ratio_p99);
    if (round_ratio_p50.size() > 1) {
      auto spread = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        char text[64];
        std::snprintf(text, sizeof text, "%.2f (%.2f..%.2f)", v[v.size() / 2], v.front(), v.back());
        return std::string(text);
      };
      std::printf(
          "%-30s per round (%zu), median (range): x p50 %s, x p99 %s; pooled, 95%% interval over rounds: x p50 "
          "%.2f..%.2f, x p99 %.2f..%.2f\n",
          "", round_ratio_p50.size(), spread(round_ratio_p50).c_str(), spread(round_ratio_p99).c_str(),
          interval50.first, interval50.second, interval99.first, interval99.second);
      std::fflush(stdout);
    }
    for (auto& [m, s] : stats) entry[mode_name(m)] = to_json(s);
    entry["bus_publish_call"] = to_json(publish);
    for (auto& [m, v] : raw_send_us) entry[std::string(mode_name(m)) + "_send_call"] = to_json(summarize(v));
    results.push_back(std::move(entry));
  }
  std::printf(
      "  x = bus / raw (raw copies the payload into a zmq::message_t as ordinary code would; rawzc hands it\n"
      "  over by reference, as the bus does). pub = time spent inside Context::publish() on the sender.\n"
      "  cpus: all = threads placed by the scheduler; 1 = every thread of the run confined to one CPU.\n");
  return results;
}

}  // namespace vita_bench
