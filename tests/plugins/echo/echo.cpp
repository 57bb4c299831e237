// test.echo: a service that answers with the request's fields, after a configurable delay,
// or fails when asked to; the server side of the service tests.
#include <vita/vita.hpp>

#include <stdexcept>
#include <thread>

namespace {

class Echo final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.echo", vita::Kind::utility, "Answers requests with their own fields");
    c.offer("echo", "record", "record", "Returns the request's fields plus {echoed_by}");
    c.param("delay_ms", vita::ParamType::integer, "Time before answering").def(0).range(0, 60000);
    return c;
  }

  void configure(const vita::Params& p) override { delay_ = std::chrono::milliseconds(p.get<long long>("delay_ms")); }

  vita::Message on_request(vita::Context& ctx, std::string_view, const vita::Message& request) override {
    auto in = vita::msg::Record::from_message(request);
    if (in.fields.value("fail", false)) throw std::runtime_error("asked to fail");
    auto delay =
        in.fields.contains("delay_ms") ? std::chrono::milliseconds(in.fields["delay_ms"].get<long long>()) : delay_;
    if (delay.count()) std::this_thread::sleep_for(delay);
    vita::msg::Record out;
    out.fields = in.fields;
    out.fields["echoed_by"] = ctx.node_id();
    return out.to_message();
  }

 private:
  std::chrono::milliseconds delay_{0};
};

}  // namespace

VITA_PLUGIN(Echo)
