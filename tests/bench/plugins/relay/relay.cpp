// bench.relayN: forwards every message unchanged. The header's steady_ns is kept (the host
// stamps only a zero one), so the sink at the end of a chain sees end-to-end latency.
#include <vita/vita.hpp>

#ifndef BENCH_RELAY_NAME
#error "BENCH_RELAY_NAME must name the plugin"
#endif

namespace {

class Relay final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c(BENCH_RELAY_NAME, vita::Kind::utility, "Benchmark relay: forwards what it receives");
    c.input("in", "any", "Messages to forward");
    c.output("out", "record", "The same messages");
    return c;
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override { ctx.publish("out", in.message); }
};

}  // namespace

VITA_PLUGIN(Relay)
