// bench.sink: measures now - header.steady_ns for every message and, once it has `count`
// samples after `warmup` messages, asks the pipeline to stop. The samples are kept in memory
// and written to out_file in stop(), so that file I/O never lands in the measured path.
//
// out_file: "first_rx_ns <steady ns of the first message>", "received <n>", then one
// latency in nanoseconds per line.
#include <vita/vita.hpp>

#include <fstream>
#include <vector>

namespace {

class Sink final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("bench.sink", vita::Kind::utility, "Benchmark sink: records one-way latencies");
    c.input("in", "any", "Timestamped messages");
    c.param("warmup", vita::ParamType::integer, "Messages received before recording starts").def(0).at_least(0);
    c.param("count", vita::ParamType::integer, "Samples to record before asking to stop (0: never stop)")
        .def(0)
        .at_least(0);
    c.param("out_file", vita::ParamType::string, "Where stop() writes the samples").def("");
    return c;
  }

  void configure(const vita::Params& p) override {
    warmup_ = p.get<long long>("warmup");
    count_ = p.get<long long>("count");
    out_file_ = p.get<std::string>("out_file");
    if (out_file_.empty()) throw vita::ConfigError("out_file", "bench.sink needs out_file");
    latencies_.reserve(static_cast<std::size_t>(count_ > 0 ? count_ : 100000));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const std::int64_t now = vita::steady_now_ns();
    if (received_++ == 0) first_rx_ns_ = now;
    if (received_ <= warmup_) return;
    if (count_ > 0 && static_cast<long long>(latencies_.size()) >= count_) return;
    latencies_.push_back(now - in.message.header.steady_ns);
    if (count_ > 0 && static_cast<long long>(latencies_.size()) == count_)
      ctx.request_stop("bench.sink has its samples");
  }

  void stop(vita::Context&) override {
    std::ofstream out(out_file_, std::ios::trunc);
    out << "first_rx_ns " << first_rx_ns_ << "\nreceived " << received_ << '\n';
    for (auto ns : latencies_) out << ns << '\n';
  }

 private:
  long long warmup_ = 0, count_ = 0, received_ = 0;
  std::int64_t first_rx_ns_ = 0;
  std::string out_file_;
  std::vector<std::int64_t> latencies_;
};

}  // namespace

VITA_PLUGIN(Sink)
