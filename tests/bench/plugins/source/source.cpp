// bench.source: publishes records carrying a payload blob at a mean rate, stamping the
// header's steady clock immediately before publish() so that a consumer's now - steady_ns
// is the one-way latency through the bus (envelope encoding, send, receive, decoding). The
// send times come from a SendSchedule, which vita_bench's raw senders share, so that bus and
// raw messages can take turns on one timeline (schedule_*).
#include "send_schedule.hpp"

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
    c.param("schedule_start_ns", vita::ParamType::integer,
            "Steady-clock time (ns) the send timeline starts from (0: when the node starts)")
        .def(0)
        .at_least(0);
    c.param("schedule_senders", vita::ParamType::integer, "Senders taking turns on the timeline").def(1).range(1, 64);
    c.param("schedule_sender", vita::ParamType::integer, "This source's place among them, from 0").def(0).range(0, 63);
    c.param("schedule_seed", vita::ParamType::integer, "Seed the timeline is drawn from (same for every sender)")
        .def(1)
        .at_least(0);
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
    start_ns_ = p.get<long long>("schedule_start_ns");
    senders_ = static_cast<int>(p.get<long long>("schedule_senders"));
    sender_ = static_cast<int>(p.get<long long>("schedule_sender"));
    if (sender_ >= senders_)
      throw vita::ConfigError("schedule_sender", "schedule_sender " + std::to_string(sender_) +
                                                     " is not below schedule_senders " + std::to_string(senders_));
    seed_ = static_cast<std::uint64_t>(p.get<long long>("schedule_seed"));
    at_start_ = p.get<bool>("publish_at_start");
    times_file_ = p.get<std::string>("publish_times_file");
    if (!times_file_.empty()) publish_ns_.reserve(100000);
  }

  void start(vita::Context& ctx) override {
    const std::int64_t now = vita::steady_now_ns();
    schedule_.emplace(start_ns_ > 0 ? start_ns_ : now, period_, jitter_, senders_, sender_, seed_);
    if (at_start_) send(ctx);
    arm(ctx);
  }

  void on_timer(vita::Context& ctx, int) override {
    // The timer is re-armed for the next slot on every tick, so that the sends follow the
    // schedule's irregular gaps (see vita_bench's kJitter for why they are irregular).
    send(ctx);
    arm(ctx);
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

  void arm(vita::Context& ctx) {
    if (timer_ >= 0) ctx.cancel_timer(timer_);
    const std::int64_t now = vita::steady_now_ns();
    timer_ = ctx.add_timer(std::chrono::nanoseconds(schedule_->next_after(now) - now));
  }

  std::chrono::nanoseconds period_{};
  double jitter_ = 0;
  std::int64_t start_ns_ = 0;
  int senders_ = 1, sender_ = 0;
  std::uint64_t seed_ = 1;
  std::optional<vita_bench::SendSchedule> schedule_;
  int timer_ = -1;
  vita::Blob payload_;
  bool at_start_ = false;
  long long n_ = 0;
  std::string times_file_;
  std::vector<std::int64_t> publish_ns_;
};

}  // namespace

VITA_PLUGIN(Source)
