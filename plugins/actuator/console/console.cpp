// actuator.console: the robot's voice in a terminal. Prints each utterance with its emotion
// and gesture, so a session can be followed (and scripted) without hardware.
#include <vita/vita.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>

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
    stream_ = stream;
    show_expression_ = p.get<bool>("show_expression");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "text") {
      if (!out_) return;
      print(ctx, listener_ + ": " + vita::msg::Text::from_message(in.message).text);
      return;
    }
    const auto u = vita::msg::Utterance::from_message(in.message);
    std::string expression;
    if (show_expression_ && (!u.emotion.empty() || !u.gesture.empty()))
      expression = "  [" + u.emotion + (u.emotion.empty() || u.gesture.empty() ? "" : ", ") + u.gesture + "]";
    if (out_ && !print(ctx, speaker_ + ": " + u.text + expression)) return;
    vita::msg::Event done;
    done.label = "spoken";
    // The kind of line (greeting, follow_up, closing...) tells listeners such as a simulated
    // coachee whether the robot asked something.
    done.data = {{"text", u.text}, {"kind", u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()}};
    ctx.publish("spoken", done.to_message());
  }

 private:
  // Prints one line; false once the stream is gone. A reader that went away (vita run | head,
  // a closed terminal) leaves no one to coach, so the pipeline is asked to stop, once: the
  // host ignores SIGPIPE, and the failed write (EPIPE) is how the node learns of it.
  bool print(vita::Context& ctx, const std::string& line) {
    if (closed_) return false;
    errno = 0;
    if (std::fprintf(out_, "%s\n", line.c_str()) >= 0 && std::fflush(out_) == 0) return true;
    closed_ = true;
    const int error = errno;
    ctx.request_stop(stream_ +
                     (error == EPIPE ? std::string(" closed") : " failed: " + std::string(std::strerror(error))));
    return false;
  }

  std::string speaker_, listener_, stream_ = "stdout";
  bool closed_ = false;
  std::FILE* out_ = stdout;
  bool show_expression_ = true;
};

}  // namespace

VITA_PLUGIN(Console)
