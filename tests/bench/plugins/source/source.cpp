// bench.source: publishes records carrying a payload blob at a fixed rate, stamping the
// header's steady clock immediately before publish() so that a consumer's now - steady_ns
// is the one-way latency through the bus (envelope encoding, send, receive, decoding).
#include "send_intervals.hpp"

#include <vita/vita.hpp>

#include <fstream>
#include <memory>
#include <optional>
#include <vector>

namespace {

class Source final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("bench.source", vita::Kind::sensor, "Benchmark source: timestamped payloads at a fixed rate");
    c.output("out", "record", "{n}, payload as blob 0");
    c.param("rate_hz", vita::ParamType::number, "Messages per second").def(500.0).range(0.001, 1e6);
    c.param("payload_bytes", vita::ParamType::integer, "Blob size per message").def(64).range(0, 256 << 20);
    c.param("jitter", vita::ParamType::number,
            "Each interval drawn uniformly from period x [1 - jitter, 1 + jitter] (0: a fixed grid)")
        .def(0.0)
        .range(0.0, 0.9);
    c.param("publish_at_start", vita::ParamType::boolean, "Publish one message from start()").def(false);
    c.param("publish_times_file", vita::ParamType::string, "Where stop() writes how long each publish() took, ns")
        .def("");
    return c;
  }

  void configure(const vita::Params& p) override {
    period_ = std::chrono::nanoseconds(static_cast<long long>(1e9 / p.get<double>("rate_hz")));
    // One immutable buffer shared by every message: a sensor hands the bus a buffer it has
    // filled, and the bus must not copy it, so building a fresh one here would only measure
    // this plugin's memcpy.
    const auto bytes = static_cast<std::size_t>(p.get<long long>("payload_bytes"));
    if (bytes > 0) payload_ = vita::Blob::from_vector(std::vector<std::byte>(bytes, std::byte{0x5a}));
    jitter_ = p.get<double>("jitter");
    intervals_.emplace(period_, jitter_);
    at_start_ = p.get<bool>("publish_at_start");
    times_file_ = p.get<std::string>("publish_times_file");
    if (!times_file_.empty()) publish_ns_.reserve(100000);
  }

  void start(vita::Context& ctx) override {
    if (at_start_) send(ctx);
    timer_ = ctx.add_timer(intervals_->next());
  }

  void on_timer(vita::Context& ctx, int) override {
    // A fixed grid keeps a fixed phase to the kernel's periodic tick for the whole run, so a
    // run either meets the tick on every hop or never does; irregular intervals give every
    // message the same chance. The timer is re-armed with the next interval on each tick.
    if (jitter_ > 0) {
      ctx.cancel_timer(timer_);
      timer_ = ctx.add_timer(intervals_->next());
    }
    send(ctx);
  }

  void stop(vita::Context&) override {
    if (times_file_.empty()) return;
    std::ofstream out(times_file_, std::ios::trunc);
    for (auto ns : publish_ns_) out << ns << '\n';
  }

 private:
  void send(vita::Context& ctx) {
    vita::msg::Record r;
    r.fields = {{"n", ++n_}};
    vita::Message m = r.to_message();
    if (payload_.size() > 0) {
      m.body.edit()["payload"] = {{"blob", 0}};
      m.blobs.push_back(payload_);
    }
    const std::int64_t t = vita::steady_now_ns();
    m.header.steady_ns = t;
    ctx.publish("out", std::move(m));
    // The sender's share of the hop: stamping, envelope encoding and handing frames to ZeroMQ.
    if (!times_file_.empty()) publish_ns_.push_back(vita::steady_now_ns() - t);
  }

  std::chrono::nanoseconds period_{};
  double jitter_ = 0;
  std::optional<vita_bench::SendIntervals> intervals_;
  int timer_ = -1;
  vita::Blob payload_;
  bool at_start_ = false;
  long long n_ = 0;
  std::string times_file_;
  std::vector<std::int64_t> publish_ns_;
};

}  // namespace

VITA_PLUGIN(Source)
