// test.relay: passes each record on, after a service call, as utility.speech_stream does with
// a sentence (input -> moderation call -> publish from the reply handler). The hop in the
// middle of the runtime stress tests: every message it handles goes through a SUB, a DEALER
// and the service's ROUTER, with random busy spells of its own in between.
#include <vita/vita.hpp>

#include <chrono>
#include <random>

namespace {

class Relay final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.relay", vita::Kind::utility, "Passes records on after a call to `target`");
    c.input("in", "record", "Records to pass on ({n, ...})");
    c.call("target", "record", "record", "Called with each record before it is passed on", false);
    c.output("out", "record", "The record, once `target` answered (at once when it is not wired)");
    c.output("events", "record", "{n, status} for each call, published before `out`");
    c.param("max_busy_us", vita::ParamType::integer, "Each message keeps the node busy up to this long (random)")
        .def(0)
        .range(0, 1000000);
    c.param("seed", vita::ParamType::integer, "Seed of the busy spells").def(1);
    return c;
  }

  void configure(const vita::Params& p) override {
    max_busy_us_ = p.get<long long>("max_busy_us");
    random_.seed(static_cast<std::uint32_t>(p.get<long long>("seed")));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    busy();
    const auto record = vita::msg::Record::from_message(in.message);
    vita::msg::Record request;
    request.fields = record.fields;
    ctx.call(
        "target", request.to_message(), std::chrono::milliseconds(60000), [this, &ctx, record](vita::CallResult r) {
          busy();
          vita::msg::Record event;
          event.fields = {{"n", record.fields.value("n", 0LL)}, {"status", std::string(vita::to_string(r.status))}};
          ctx.publish("events", event.to_message());
          ctx.publish("out", record.to_message());
        });
  }

 private:
  // Spins rather than sleeps: a busy node, not a waiting one, is what lets traffic pile up.
  void busy() {
    if (max_busy_us_ <= 0) return;
    const auto us = std::uniform_int_distribution<long long>(0, max_busy_us_)(random_);
    const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(us);
    while (std::chrono::steady_clock::now() < until) {
    }
  }

  long long max_busy_us_ = 0;
  std::mt19937 random_;
};

}  // namespace

VITA_PLUGIN(Relay)
