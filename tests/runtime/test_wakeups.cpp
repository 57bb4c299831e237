// Stress tests of the node loop's wake-ups (Ports::wait and the Readiness of each socket).
// test.pinger keeps exactly one record in flight: it goes out, through test.relay, which
// calls a service (test.echo) and publishes from the reply handler, and comes back; the next
// leaves only after a random pause. Nothing else can then wake a node whose ZMQ_FD signal was
// lost (a timer does not: the loop leaves sockets it believes empty alone), so a lost wake-up
// anywhere on the round trip stalls the run for good and shows as round trips missing from
// the pinger's log, whatever the machine's load. The watchdog only ends a stalled run; the
// figures printed (round trip p50 / max) are for reading, not asserted.
#include "runtime_helpers.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

using namespace vita_test;
using vita::core::RunOutcome;

namespace {

struct PingLog {
  std::vector<double> round_trip_ms;
  std::vector<std::string> unexpected;
  bool done = false;
};

PingLog read_ping_log(const fs::path& file) {
  PingLog log;
  for (const auto& line : read_lines(file)) {
    if (line.rfind("done ", 0) == 0) {
      log.done = true;
    } else if (line.rfind("unexpected", 0) == 0) {
      log.unexpected.push_back(line);
    } else {
      std::istringstream in(line);
      long long n = 0, ns = 0;
      in >> n >> ns;
      log.round_trip_ms.push_back(static_cast<double>(ns) / 1e6);
    }
  }
  return log;
}

// Runs the pipeline until the pinger asks to stop, or ends it after `limit` (a stall).
RunOutcome run_with_watchdog(vita::core::Runtime& runtime, std::chrono::seconds limit) {
  std::mutex mutex;
  std::condition_variable finished;
  bool over = false;
  std::thread watchdog([&] {
    std::unique_lock lock(mutex);
    if (!finished.wait_for(lock, limit, [&] { return over; }))
      runtime.request_stop("watchdog: the round trips stalled");
  });
  runtime.start();
  const RunOutcome outcome = runtime.wait();
  {
    std::lock_guard lock(mutex);
    over = true;
  }
  finished.notify_one();
  watchdog.join();
  return outcome;
}

std::string relay_pipeline(const std::string& transport, long long count, long long max_pause_us, long long max_busy_us,
                           long long tick_us, long long seed, const fs::path& log) {
  return pipeline_header("wakeups", transport) + R"(
[[node]]
id = "pinger"
plugin = "test.pinger"
params = { count = )" +
         std::to_string(count) + ", max_pause_us = " + std::to_string(max_pause_us) +
         ", tick_us = " + std::to_string(tick_us) + ", seed = " + std::to_string(seed) + R"(, log_file = ")" +
         log.string() + R"(" }
inputs = { pong = "relay/out" }

[[node]]
id = "relay"
plugin = "test.relay"
params = { max_busy_us = )" +
         std::to_string(max_busy_us) + ", seed = " + std::to_string(seed + 1) + R"( }
inputs = { in = "pinger/ping" }
calls = { target = "echo/echo" }

[[node]]
id = "echo"
plugin = "test.echo"

[[node]]
id = "events"
plugin = "test.sink"
inputs = { in = { from = "relay/events", queue = 2000 } }
)";
}

void print_figures(const std::string& what, std::vector<double> ms) {
  if (ms.empty()) return;
  std::sort(ms.begin(), ms.end());
  std::printf("  %-44s %6zu round trips, p50 %.3f ms, max %.3f ms\n", what.c_str(), ms.size(), ms[ms.size() / 2],
              ms.back());
}

}  // namespace

TEST_CASE("one message in flight at a time with random pauses: no round trip is ever stalled", "[runtime][wakeups]") {
  struct Setting {
    std::string transport;
    long long max_pause_us, max_busy_us, tick_us;
  };
  // Pauses around the length of a hop (tens of microseconds) and of a busy handler hit the
  // moments a signal can slip between a read and a wait; a fast pinger timer keeps its loop
  // going round while it waits for the record to come back.
  const Setting s = GENERATE(Setting{"inproc", 200, 0, 50}, Setting{"inproc", 2000, 300, 100},
                             Setting{"inproc", 50, 50, 20}, Setting{"ipc", 500, 100, 50}, Setting{"tcp", 500, 100, 50});
  const long long count = 1500;
  INFO("transport " << s.transport << ", pauses up to " << s.max_pause_us << " us, busy up to " << s.max_busy_us
                    << " us");
  TempDir dir;
  const auto log = dir / "ping.log";
  auto runtime = make_runtime(
      dir.write("p.toml", relay_pipeline(s.transport, count, s.max_pause_us, s.max_busy_us, s.tick_us, 7, log)));
  const RunOutcome outcome = run_with_watchdog(*runtime, std::chrono::seconds(120));
  INFO("stop reason: " << runtime->stop_reason());
  CHECK(outcome == RunOutcome::stop_requested);
  const PingLog ping = read_ping_log(log);
  CHECK(ping.unexpected.empty());
  CHECK(ping.done);
  CHECK(ping.round_trip_ms.size() == static_cast<std::size_t>(count));
  print_figures(
      s.transport + ", pause " + std::to_string(s.max_pause_us) + " us, busy " + std::to_string(s.max_busy_us) + " us",
      ping.round_trip_ms);
}
