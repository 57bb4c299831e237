// A node that ignores the stop deadline: its stop() blocks for `hold_ms`, far beyond the
// pipeline's stop_deadline_ms, and then still uses its context (logs, reads the stop reason,
// publishes), as a node stuck in a driver call that finally returns would. The runtime
// abandons its thread; nothing it uses may be gone when it wakes.
//
// Built three times (CMakeLists.txt): test.stubborn, a robot that reports each utterance as
// spoken (as actuator.console does); and stand-ins named actuator.speaker (reports the first
// audio as spoken: the line of vita say) and utility.recorder (takes anything: the record of
// vita transcribe), with the parameters those commands give them.
#include <vita/vita.hpp>

#include <chrono>
#include <thread>

namespace {

#if defined(STUBBORN_AS_ROBOT)
constexpr const char* kName = "test.stubborn";
#elif defined(STUBBORN_AS_SPEAKER)
constexpr const char* kName = "actuator.speaker";
#else
constexpr const char* kName = "utility.recorder";
#endif

class Stubborn final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c(kName, vita::Kind::actuator, "Ignores the stop deadline (a test fixture)");
#if defined(STUBBORN_AS_ROBOT)
    c.input("utterance", "utterance", "Lines to say");
    c.output("spoken", "event", "label spoken, data {text, kind}");
#elif defined(STUBBORN_AS_SPEAKER)
    c.input("audio", "audio", "Speech");
    c.output("spoken", "event", "label spoken, after the first audio");
    c.param("directory", vita::ParamType::path, "Ignored").def("");
    c.param("encoding", vita::ParamType::string, "Ignored").def("pcm16");
#else
    c.input("in", "any", "Anything");
    c.param("file", vita::ParamType::path, "Ignored").def("");
#endif
    c.param("hold_ms", vita::ParamType::integer, "How long stop() blocks").def(3000).range(0, 600000);
    return c;
  }

  void configure(const vita::Params& p) override { hold_ = std::chrono::milliseconds(p.get<long long>("hold_ms")); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
#if defined(STUBBORN_AS_ROBOT)
    const auto u = vita::msg::Utterance::from_message(in.message);
    vita::msg::Event done;
    done.label = "spoken";
    done.data = {{"text", u.text},
                 { "kind",
                   u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string() }};
    ctx.publish("spoken", done.to_message());
#elif defined(STUBBORN_AS_SPEAKER)
    (void)in;
    if (spoken_) return;
    spoken_ = true;
    vita::msg::Event done;
    done.label = "spoken";
    ctx.publish("spoken", done.to_message());
#else
    (void)ctx;
    (void)in;
#endif
  }

  void stop(vita::Context& ctx) override {
    std::this_thread::sleep_for(hold_);
    const std::string why = ctx.stop_reason();
    ctx.log().warn("stopped {} ms late ({})", hold_.count(), why);
#if !defined(STUBBORN_AS_RECORDER)
    vita::msg::Event late;
    late.label = "late";
    late.data = {{ "reason", why }};
    ctx.publish("spoken", late.to_message());
#endif
  }

 private:
  std::chrono::milliseconds hold_{3000};
  bool spoken_ = false;
};

}  // namespace

VITA_PLUGIN(Stubborn)
