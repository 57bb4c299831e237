// test.pinger: sends one numbered record at a time and waits for it to come back before the
// next, after a random pause. With one message in flight nothing else can wake a node whose
// wake-up was lost: a lost wake-up anywhere on the round trip stalls the run for good, so a
// test sees it as an incomplete log, not as a slow figure. Each round trip's duration is
// logged for the record ("n round_trip_ns"), then "done <count>".
#include <vita/vita.hpp>

#include <chrono>
#include <fstream>
#include <random>

namespace {

class Pinger final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.pinger", vita::Kind::sensor, "Sends records one at a time, each after the last came back");
    c.output("ping", "record", "{n}");
    c.input("pong", "record", "The records back, in order");
    c.param("count", vita::ParamType::integer, "Round trips, then ask the pipeline to stop").def(100).at_least(1);
    c.param("max_pause_us", vita::ParamType::integer, "Random pause before each send").def(2000).range(0, 10000000);
    c.param("tick_us", vita::ParamType::integer, "The timer that ends pauses").def(100).range(10, 1000000);
    c.param("seed", vita::ParamType::integer, "Seed of the pauses").def(1);
    c.param("log_file", vita::ParamType::string, "Where round trips are logged").def("");
    return c;
  }

  void configure(const vita::Params& p) override {
    count_ = p.get<long long>("count");
    max_pause_us_ = p.get<long long>("max_pause_us");
    tick_ = std::chrono::microseconds(p.get<long long>("tick_us"));
    random_.seed(static_cast<std::uint32_t>(p.get<long long>("seed")));
    const auto file = p.get<std::string>("log_file");
    if (!file.empty()) {
      log_.open(file, std::ios::trunc);
      if (!log_) throw vita::ConfigError("log_file", "cannot write " + file);
    }
  }

  void start(vita::Context& ctx) override {
    ctx.add_timer(tick_);
    schedule();
  }

  void on_timer(vita::Context& ctx, int) override {
    if (waiting_ || sent_ >= count_ || std::chrono::steady_clock::now() < send_at_) return;
    vita::msg::Record r;
    r.fields = {{"n", ++sent_}};
    waiting_ = true;
    sent_time_ = std::chrono::steady_clock::now();
    ctx.publish("ping", r.to_message());
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const long long n = vita::msg::Record::from_message(in.message).fields.value("n", 0LL);
    const auto round_trip = std::chrono::steady_clock::now() - sent_time_;
    if (n != sent_ || !waiting_) {
      if (log_.is_open()) log_ << "unexpected " << n << " while waiting for " << sent_ << std::endl;
      return;
    }
    waiting_ = false;
    if (log_.is_open())
      log_ << n << ' ' << std::chrono::duration_cast<std::chrono::nanoseconds>(round_trip).count() << std::endl;
    if (n == count_) {
      if (log_.is_open()) log_ << "done " << n << std::endl;
      ctx.request_stop("all round trips done");
      return;
    }
    schedule();
  }

 private:
  void schedule() {
    send_at_ = std::chrono::steady_clock::now() +
               std::chrono::microseconds(std::uniform_int_distribution<long long>(0, max_pause_us_)(random_));
  }

  long long count_ = 100, max_pause_us_ = 2000, sent_ = 0;
  std::chrono::microseconds tick_{100};
  std::chrono::steady_clock::time_point send_at_, sent_time_;
  bool waiting_ = false;
  std::mt19937 random_;
  std::ofstream log_;
};

}  // namespace

VITA_PLUGIN(Pinger)
