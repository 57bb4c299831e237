// actuator.console: the robot's voice in a terminal. Prints each utterance with its emotion
// and gesture, so a session can be followed (and scripted) without hardware.
#include <vita/vita.hpp>

#include <cstdio>

namespace {

class Console final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.console", vita::Kind::actuator, "Prints utterances and text to the terminal");
    c.optional_input("utterance", "utterance", "Lines for the robot to say");
    c.optional_input("text", "text", "Plain text to show (e.g. what the coachee said)");
    c.output("spoken", "event", "label \"spoken\" after each utterance is printed, data {text, kind}");
    c.param("speaker", vita::ParamType::string, "Name printed before utterances").def("robot");
    c.param("listener", vita::ParamType::string, "Name printed before text").def("you");
    c.param("stream", vita::ParamType::string, "Where to print; none prints nothing (headless and simulated runs)")
        .def("stdout")
        .one_of({"stdout", "stderr", "none"});
    c.param("show_expression", vita::ParamType::boolean, "Print emotion and gesture").def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    speaker_ = p.get<std::string>("speaker");
    listener_ = p.get<std::string>("listener");
    const auto stream = p.get<std::string>("stream");
    out_ = stream == "none" ? nullptr : stream == "stderr" ? stderr : stdout;
    show_expression_ = p.get<bool>("show_expression");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "text") {
      if (!out_) return;
      std::fprintf(out_, "%s: %s\n", listener_.c_str(), vita::msg::Text::from_message(in.message).text.c_str());
      std::fflush(out_);
      return;
    }
    const auto u = vita::msg::Utterance::from_message(in.message);
    std::string expression;
    if (show_expression_ && (!u.emotion.empty() || !u.gesture.empty()))
      expression = "  [" + u.emotion + (u.emotion.empty() || u.gesture.empty() ? "" : ", ") + u.gesture + "]";
    if (out_) {
      std::fprintf(out_, "%s: %s%s\n", speaker_.c_str(), u.text.c_str(), expression.c_str());
      std::fflush(out_);
    }
    vita::msg::Event done;
    done.label = "spoken";
    // The kind of line (greeting, follow_up, closing...) tells listeners such as a simulated
    // coachee whether the robot asked something.
    done.data = {{"text", u.text}, {"kind", u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()}};
    ctx.publish("spoken", done.to_message());
  }

 private:
  std::string speaker_, listener_;
  std::FILE* out_ = stdout;
  bool show_expression_ = true;
};

}  // namespace

VITA_PLUGIN(Console)
