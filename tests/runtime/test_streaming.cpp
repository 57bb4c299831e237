// Streams and services between real plugin libraries over real ZeroMQ sockets, on every
// transport, and the queue policies under a slow consumer.
#include "runtime_helpers.hpp"

using namespace vita_test;
using vita::core::RunOutcome;

TEST_CASE("a stream arrives complete and in order over every transport", "[runtime][bus]") {
  const std::string transport = GENERATE(as<std::string>{}, "inproc", "ipc", "tcp");
  TempDir dir;
  const auto log = dir / "sink.log";
  const auto file = dir.write(
      "p.toml",
      counter_to_sink(pipeline_header("stream", transport),
                      "rate_hz = 2000.0, count = 300, burst = 3, payload_bytes = 1024, stop_when_done = true", log));
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::stop_requested);

  bool stopped = false;
  const auto lines = read_sink(log, &stopped);
  INFO("transport " << transport);
  REQUIRE(lines.size() == 300);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(lines[i].n == static_cast<long long>(i + 1));
    CHECK(lines[i].seq == i + 1);
    CHECK(lines[i].dropped_before == 0);
    CHECK(lines[i].blob_bytes == 1024);
  }
  CHECK(stopped);
  const auto stats = runtime->input_stats();
  REQUIRE(stats.size() == 1);
  CHECK(stats[0].received == 300);
  CHECK(stats[0].dropped == 0);
}

TEST_CASE("tcp endpoints bind to 127.0.0.1 by default", "[runtime][bus]") {
  TempDir dir;
  const auto file = dir.write("p.toml", pipeline_header("tcp", "tcp") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 100.0, count = 1, stop_when_done = true }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  const auto endpoints = runtime->output_endpoints();
  REQUIRE(endpoints.size() == 1);
  CHECK(endpoints[0].first == "src/out");
  CHECK(endpoints[0].second.rfind("tcp://127.0.0.1:", 0) == 0);
  runtime->wait();
}

namespace {
std::string caller_pipeline(const std::string& transport, bool sync, const std::string& request, int count,
                            int deadline_ms, int echo_delay_ms, const fs::path& bodies) {
  return pipeline_header("services", transport) + R"(
[[node]]
id = "echo"
plugin = "test.echo"
params = { delay_ms = )" +
         std::to_string(echo_delay_ms) + R"( }

[[node]]
id = "caller"
plugin = "test.caller"
params = { rate_hz = 200.0, count = )" +
         std::to_string(count) + ", deadline_ms = " + std::to_string(deadline_ms) +
         ", sync = " + (sync ? "true" : "false") + ", request = " + request + R"( }
calls = { target = "echo/echo" }

[[node]]
id = "sink"
plugin = "test.sink"
params = { body_file = ")" +
         bodies.string() + R"(" }
inputs = { in = { from = "caller/results", queue = 100 } }
)";
}

std::vector<nlohmann::json> read_bodies(const fs::path& file) {
  std::vector<nlohmann::json> out;
  for (const auto& line : read_lines(file)) out.push_back(nlohmann::json::parse(line).at("fields"));
  return out;
}
}  // namespace

TEST_CASE("services answer over every transport", "[runtime][services]") {
  const std::string transport = GENERATE(as<std::string>{}, "inproc", "ipc", "tcp");
  const bool sync = GENERATE(false, true);
  INFO("transport " << transport << (sync ? " call_sync" : " call"));
  TempDir dir;
  const auto bodies = dir / "bodies.jsonl";
  auto runtime =
      make_runtime(dir.write("p.toml", caller_pipeline(transport, sync, "{ word = \"hi\" }", 20, 2000, 0, bodies)));
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::stop_requested);
  const auto results = read_bodies(bodies);
  REQUIRE(results.size() == 20);
  for (std::size_t i = 0; i < results.size(); ++i) {
    CHECK(results[i]["status"] == "ok");
    CHECK(results[i]["reply"]["echoed_by"] == "echo");
    CHECK(results[i]["reply"]["word"] == "hi");
  }
}

TEST_CASE("a call past its deadline times out, a throwing service gives a remote error", "[runtime][services]") {
  const bool sync = GENERATE(false, true);
  TempDir dir;
  const auto bodies = dir / "bodies.jsonl";
  SECTION("timeout, and the late reply is discarded") {
    auto runtime = make_runtime(dir.write("p.toml", caller_pipeline("inproc", sync, "{}", 2, 50, 200, bodies)));
    runtime->start();
    runtime->wait();
    const auto results = read_bodies(bodies);
    REQUIRE(results.size() == 2);
    for (const auto& r : results) {
      CHECK(r["status"] == "timeout");
      CHECK_FALSE(r.contains("reply"));
    }
  }
  SECTION("remote error") {
    auto runtime =
        make_runtime(dir.write("p.toml", caller_pipeline("inproc", sync, "{ fail = true }", 3, 1000, 0, bodies)));
    runtime->start();
    runtime->wait();
    const auto results = read_bodies(bodies);
    REQUIRE(results.size() == 3);
    for (const auto& r : results) {
      CHECK(r["status"] == "remote_error");
      CHECK(r["error"].get<std::string>().find("asked to fail") != std::string::npos);
    }
  }
}

TEST_CASE("a node that serves calls while a stream arrives misses neither, over every transport",
          "[runtime][bus][services]") {
  // One node reads a stream and answers a service at once, its caller has many calls in
  // flight: every kind of socket a node loop waits on (SUB, ROUTER, DEALER, control) is busy
  // at the same time, so a wake-up the loop misses shows as a lost message or a timeout.
  const std::string transport = GENERATE(as<std::string>{}, "inproc", "ipc", "tcp");
  INFO("transport " << transport);
  TempDir dir;
  const auto stream_log = dir / "busy.log";
  const auto acks = dir / "acks.log";
  const auto bodies = dir / "bodies.jsonl";
  const auto file = dir.write("p.toml", pipeline_header("busy", transport) + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 2000.0, count = 400, ack_file = ")" +
                                            acks.string() + R"(" }

[[node]]
id = "busy"
plugin = "test.sink"
params = { log_file = ")" + stream_log.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 1000 } }

[[node]]
id = "caller"
plugin = "test.caller"
params = { rate_hz = 1000.0, count = 300, deadline_ms = 5000 }
calls = { target = "busy/stats" }

[[node]]
id = "results"
plugin = "test.sink"
params = { body_file = ")" + bodies.string() +
                                            R"(" }
inputs = { in = { from = "caller/results", queue = 1000 } }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::stop_requested);
  CHECK_FALSE(runtime->abandoned_threads());

  const auto results = read_bodies(bodies);
  REQUIRE(results.size() == 300);
  long long seen_before = 0;
  for (const auto& r : results) {
    REQUIRE(r["status"] == "ok");
    // The service reports how much of the stream it had read: it never goes back.
    const long long seen = r["reply"]["received"].get<long long>();
    CHECK(seen >= seen_before);
    seen_before = seen;
  }
  bool stopped = false;
  const auto lines = read_sink(stream_log, &stopped);
  CHECK(stopped);
  const auto published = read_lines(acks).size();
  REQUIRE(published > 0);
  REQUIRE(lines.size() == published);
  for (std::size_t i = 0; i < lines.size(); ++i) CHECK(lines[i].n == static_cast<long long>(i + 1));
}

TEST_CASE("drop_oldest keeps the newest messages and counts every drop", "[runtime][queues]") {
  TempDir dir;
  const auto log = dir / "sink.log";
  const auto file = dir.write("p.toml", pipeline_header("drop") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 50.0, burst = 100, count = 100, stop_when_done = true }

[[node]]
id = "sink"
plugin = "test.sink"
params = { delay_ms = 20, log_file = ")" + log.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 4, policy = "drop_oldest" } }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  runtime->wait();
  const auto lines = read_sink(log);
  const auto stats = runtime->input_stats();
  REQUIRE(stats.size() == 1);
  // Every message is either delivered or counted as dropped, and the newest survives.
  CHECK(stats[0].dropped > 0);
  CHECK(stats[0].received == 100);
  unsigned long long reported_drops = 0;
  for (const auto& l : lines) reported_drops += l.dropped_before;
  CHECK(lines.size() + stats[0].dropped == 100);
  CHECK(reported_drops == stats[0].dropped);
  REQUIRE(!lines.empty());
  CHECK(lines.back().n == 100);
  CHECK(lines.size() <= 10);  // a burst of 100 into a queue of 4 at 20 ms per message
}

TEST_CASE("block holds the producer back and loses nothing", "[runtime][queues]") {
  TempDir dir;
  const auto log = dir / "sink.log";
  const auto ack = dir / "ack.log";
  const auto file = dir.write("p.toml", pipeline_header("block") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 20.0, burst = 60, count = 60, stop_when_done = true, ack_file = ")" +
                                            ack.string() + R"(" }

[[node]]
id = "sink"
plugin = "test.sink"
params = { delay_ms = 5, log_file = ")" + log.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 2, policy = "block" } }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  runtime->wait();
  const auto lines = read_sink(log);
  REQUIRE(lines.size() == 60);
  for (std::size_t i = 0; i < lines.size(); ++i) CHECK(lines[i].n == static_cast<long long>(i + 1));
  CHECK(runtime->input_stats()[0].dropped == 0);
  CHECK(read_lines(ack).size() == 60);
}

TEST_CASE("a drop_oldest and a block consumer of one port each get their policy", "[runtime][queues]") {
  TempDir dir;
  const auto slow = dir / "slow.log";
  const auto safe = dir / "safe.log";
  const auto file = dir.write("p.toml", pipeline_header("mixed") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 20.0, burst = 40, count = 40, stop_when_done = true }

[[node]]
id = "lossy"
plugin = "test.sink"
params = { delay_ms = 10, log_file = ")" + slow.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 2 } }

[[node]]
id = "lossless"
plugin = "test.sink"
params = { delay_ms = 2, log_file = ")" + safe.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 2, policy = "block" } }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  runtime->wait();
  CHECK(read_sink(safe).size() == 40);
  const auto lossy = read_sink(slow);
  CHECK(lossy.size() < 40);
  CHECK(lossy.back().n == 40);
}

TEST_CASE("a service request is answered after every input message sent before it", "[runtime][ordering]") {
  // A sensor's burst (valence samples) followed by a request that depends on them (the
  // session's observe): the node must have handled the burst when it answers, whatever its
  // queue holds. The tree publishes 40 messages and then calls the sink in the same tick.
  TempDir dir;
  std::string publishes;
  for (int i = 1; i <= 40; ++i)
    publishes +=
        "  { type = \"Publish\", topic = \"data\", message = \"record\", body = { fields = { n = " + std::to_string(i) +
        " } } },\n";
  const auto file = dir.write("p.toml", pipeline_header("ordering") + R"(
[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = { from = "tree/data", queue = 64 } }

[tree]
root = "main"

[tree.nodes.main]
type = "Sequence"
children = [
)" + publishes + R"(  { type = "CallService", service = "sink/stats", store = "stats" },
  { type = "Condition", key = "stats.fields.received", op = "==", value = 40 },
  { type = "Condition", key = "stats.fields.last_n", op = "==", value = 40 },
]
)");
  for (int run = 0; run < 5; ++run) {
    auto runtime = make_runtime(file);
    runtime->start();
    CHECK(runtime->wait() == RunOutcome::tree_success);
  }
}
