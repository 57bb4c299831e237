// test.slow_robot: a robot that is slow to start speaking, as one whose voice takes a moment
// to come up. It reports each utterance as spoken (data {text, kind}, as actuator.console
// does), but the first only after `first_line_delay_ms`. A simulated session run with it
// must give the same records as with an instant robot: the delay is host time, which a
// simulation must not measure.
#include <vita/vita.hpp>

#include <chrono>
#include <thread>

namespace {

class SlowRobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.slow_robot", vita::Kind::actuator, "Reports utterances as spoken, the first one late");
    c.input("utterance", "utterance", "Lines to say");
    c.output("spoken", "event", "label spoken, data {text, kind}");
    c.param("first_line_delay_ms", vita::ParamType::integer, "Host time before the first line is reported spoken")
        .def(0)
        .range(0, 60000);
    return c;
  }

  void configure(const vita::Params& p) override {
    first_line_delay_ = std::chrono::milliseconds(p.get<long long>("first_line_delay_ms"));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto u = vita::msg::Utterance::from_message(in.message);
    if (lines_++ == 0) std::this_thread::sleep_for(first_line_delay_);
    vita::msg::Event done;
    done.label = "spoken";
    done.data = {{"text", u.text}, {"kind", u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()}};
    ctx.publish("spoken", done.to_message());
  }

 private:
  std::chrono::milliseconds first_line_delay_{0};
  int lines_ = 0;
};

}  // namespace

VITA_PLUGIN(SlowRobot)
