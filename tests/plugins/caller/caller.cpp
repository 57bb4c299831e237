// test.caller: calls a service on a timer and publishes each outcome; the client side of
// the service tests.
#include <vita/vita.hpp>

namespace {

class Caller final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.caller", vita::Kind::utility, "Calls a service periodically and reports results");
    c.call("target", "record", "record", "The service to call");
    c.output("results", "record", "{n, status, error, reply}");
    c.param("rate_hz", vita::ParamType::number, "Calls per second").def(50.0).range(0.01, 10000);
    c.param("count", vita::ParamType::integer, "Number of calls").def(10).at_least(1);
    c.param("deadline_ms", vita::ParamType::integer, "Deadline per call").def(500).at_least(1);
    c.param("sync", vita::ParamType::boolean, "Use call_sync instead of call").def(false);
    c.param("request", vita::ParamType::table, "Extra request fields").def(nlohmann::json::object());
    c.param("stop_when_done", vita::ParamType::boolean, "Ask the pipeline to stop after the last result").def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    period_ = std::chrono::nanoseconds(static_cast<long long>(1e9 / p.get<double>("rate_hz")));
    count_ = p.get<long long>("count");
    deadline_ = std::chrono::milliseconds(p.get<long long>("deadline_ms"));
    sync_ = p.get<bool>("sync");
    request_ = p.at("request");
    stop_when_done_ = p.get<bool>("stop_when_done");
  }

  void start(vita::Context& ctx) override { ctx.add_timer(period_); }

  void on_timer(vita::Context& ctx, int) override {
    if (sent_ >= count_) return;
    const long long n = ++sent_;
    vita::msg::Record r;
    r.fields = request_;
    r.fields["n"] = n;
    if (sync_) {
      report(ctx, n, ctx.call_sync("target", r.to_message(), deadline_));
    } else {
      ctx.call("target", r.to_message(), deadline_,
               [this, &ctx, n](vita::CallResult res) { report(ctx, n, std::move(res)); });
    }
  }

 private:
  void report(vita::Context& ctx, long long n, vita::CallResult res) {
    vita::msg::Record out;
    out.fields = {{"n", n}, {"status", std::string(vita::to_string(res.status))}, {"error", res.error}};
    if (res.ok()) out.fields["reply"] = vita::msg::Record::from_message(res.reply).fields;
    ctx.publish("results", out.to_message());
    if (++done_ == count_ && stop_when_done_) ctx.request_stop("all calls done");
  }

  std::chrono::nanoseconds period_{};
  long long count_ = 0, sent_ = 0, done_ = 0;
  std::chrono::milliseconds deadline_{};
  bool sync_ = false, stop_when_done_ = true;
  nlohmann::json request_;
};

}  // namespace

VITA_PLUGIN(Caller)
