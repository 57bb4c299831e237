// test.faulty_robot: a robot that says its lines (reports each as spoken, data {text, kind},
// as actuator.console does) until line `fail_line`, where it fails the way `failure` says:
//   error: it publishes the `spoken` event of a line it could not say, with data.error set
//          (docs/session-protocol.md), and goes on saying the lines after it;
//   stop:  it asks the host to stop the pipeline, with `error` as the reason.
// The session tests run the whole session tree through it.
#include <vita/vita.hpp>

namespace {

class FaultyRobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.faulty_robot", vita::Kind::actuator, "Says lines until one fails");
    c.input("utterance", "utterance", "Lines to say");
    c.output("spoken", "event", "label spoken, data {text, kind}, and {error} for the line that failed");
    c.param("fail_line", vita::ParamType::integer, "The line that fails, from 1").def(1).range(1, 1000);
    c.param("failure", vita::ParamType::string, "error: a spoken event with data.error; stop: request_stop")
        .def("error")
        .one_of({"error", "stop"});
    c.param("error", vita::ParamType::string, "What went wrong").def("the speaker is unplugged");
    return c;
  }

  void configure(const vita::Params& p) override {
    fail_line_ = p.get<int>("fail_line");
    stop_ = p.get<std::string>("failure") == "stop";
    error_ = p.get<std::string>("error");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto u = vita::msg::Utterance::from_message(in.message);
    const bool fails = ++lines_ == fail_line_;
    if (fails && stop_) {
      ctx.request_stop(error_);
      return;
    }
    vita::msg::Event done;
    done.label = "spoken";
    done.data = {{"text", u.text}, {"kind", u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()}};
    if (fails) done.data["error"] = error_;
    ctx.publish("spoken", done.to_message());
  }

 private:
  int fail_line_ = 1;
  bool stop_ = false;
  std::string error_;
  int lines_ = 0;
};

}  // namespace

VITA_PLUGIN(FaultyRobot)
