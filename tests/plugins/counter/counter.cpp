// test.counter: publishes numbered records at a fixed rate; the producer side of the bus
// tests. Writes every number it has published (and ZeroMQ accepted) to ack_file, flushed, so
// a shutdown test can check that nothing acknowledged was lost.
#include <vita/vita.hpp>

#include <fstream>
#include <stdexcept>

namespace {

class Counter final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.counter", vita::Kind::sensor, "Publishes numbered records at a fixed rate");
    c.output("out", "record", "{n: 1, 2, ...}, with payload_bytes of payload as a blob");
    c.param("rate_hz", vita::ParamType::number, "Messages per second").def(100.0).range(0.001, 1e6);
    c.param("count", vita::ParamType::integer, "Stop publishing after this many (0: never)").def(0).at_least(0);
    c.param("burst", vita::ParamType::integer, "Messages per timer tick").def(1).range(1, 100000);
    c.param("payload_bytes", vita::ParamType::integer, "Blob size per message").def(0).range(0, 64 << 20);
    c.param("stop_when_done", vita::ParamType::boolean, "Ask the pipeline to stop after count").def(false);
    c.param("throw_after", vita::ParamType::integer, "Throw on this tick (0: never)").def(0).at_least(0);
    c.param("ack_file", vita::ParamType::string, "File listing every published n").def("");
    return c;
  }

  void configure(const vita::Params& p) override {
    period_ = std::chrono::nanoseconds(static_cast<long long>(1e9 / p.get<double>("rate_hz")));
    count_ = p.get<long long>("count");
    burst_ = p.get<long long>("burst");
    payload_ = std::vector<std::byte>(static_cast<std::size_t>(p.get<long long>("payload_bytes")), std::byte{0x5a});
    stop_when_done_ = p.get<bool>("stop_when_done");
    throw_after_ = p.get<long long>("throw_after");
    const auto ack = p.get<std::string>("ack_file");
    if (!ack.empty()) {
      ack_.open(ack, std::ios::trunc);
      if (!ack_) throw vita::ConfigError("ack_file", "cannot write " + ack);
    }
  }

  void start(vita::Context& ctx) override { ctx.add_timer(period_); }

  void on_timer(vita::Context& ctx, int) override {
    ++ticks_;
    if (throw_after_ > 0 && ticks_ >= throw_after_) throw std::runtime_error("counter told to fail");
    for (long long b = 0; b < burst_; ++b) {
      if (count_ > 0 && n_ >= count_) {
        if (stop_when_done_ && !asked_) {
          asked_ = true;
          ctx.request_stop("counted to " + std::to_string(count_));
        }
        return;
      }
      ++n_;
      vita::msg::Record r;
      r.fields = {{"n", n_}};
      vita::Message m = r.to_message();
      if (!payload_.empty()) {
        m.body.edit()["payload"] = {{"blob", 0}};
        m.blobs.push_back(vita::Blob::copy_of(payload_.data(), payload_.size()));
      }
      ctx.publish("out", std::move(m));
      if (ack_.is_open()) ack_ << n_ << '\n' << std::flush;
    }
  }

 private:
  std::chrono::nanoseconds period_{};
  long long count_ = 0, burst_ = 1, n_ = 0, ticks_ = 0, throw_after_ = 0;
  std::vector<std::byte> payload_;
  bool stop_when_done_ = false, asked_ = false;
  std::ofstream ack_;
};

}  // namespace

VITA_PLUGIN(Counter)
