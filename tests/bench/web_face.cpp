// vita_bench_web_face: from a robot line to the web face's mouth moving in chromium.
//
// The real actuator.tts_flite and actuator.web_face (the plugin libraries, their handlers
// called directly, as the host would on the line's arrival) and Debian's chromium, headless,
// showing the face (tests/web_face/driver.mjs). Each line goes to the face and to flite; flite's
// `phonemes` events go to the face as flite publishes them, and its first audio chunk stands
// for actuator.speaker's playback_start (a sound card's own latency is not in the figure).
// The page notes the frame in which the mouth first moves. Per line, on the wall clock:
//
//   utterance_to_caption   the line published -> the page has its caption and face (the DOM)
//   utterance_to_mouth     the line published -> the frame that moves the mouth (the figure)
//   utterance_to_speech    the line published -> the page starts the speech's clock (synthesis
//                          of the first sentence, the WebSocket, the page)
//   leading_silence        the speech's own silence before its first viseme (flite's `pau`)
//   frame_lateness         the viseme's due time -> the frame that draws it (the page's share)
//
//   vita_bench_web_face [--quick] [--lines N] [--out FILE]
#include "bench.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <vita_test/browser.hpp>
#include <vita_test/event.hpp>
#include <vita_test/plugin_node.hpp>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>

namespace {

using nlohmann::json;

// Lines of the length a coach says, none of them tuned for flite.
const char* const kLines[] = {
    "Hello, it is good to see you again.",
    "Tell me about something good that happened to you this week.",
    "That sounds like a lovely afternoon.",
    "What made that moment special for you?",
    "How did you feel when it happened?",
    "Thank you for sharing that with me.",
    "Is there another moment you would like to talk about?",
    "I am sorry, I did not quite follow. Could you say that again?",
    "Savouring means noticing the good moments and letting them last.",
    "See you next week, and take care.",
};

// flite's context: hands its timings to the face as they are published, and its first audio
// chunk of each line as the speaker's playback_start.
class ToFace final : public vita::testing::RecordingContext {
 public:
  ToFace(vita::Node& face, vita::Context& face_ctx) : RecordingContext("voice"), face_(face), face_ctx_(face_ctx) {}
  void publish(std::string_view port, vita::Message message) override {
    if (port == "timings") {
      face_.on_message(face_ctx_, vita::Input{"timings", message});
    } else if (port == "audio") {
      const auto id = message.body.json().value("utterance", std::string());
      if (!id.empty() && id != started_) {
        started_ = id;
        face_.on_message(face_ctx_,
                         vita::Input{"playback", vita::test::event_message("playback_start", {{"utterance", id}})});
      }
    }
  }
  const std::string& speech() const { return started_; }

 private:
  vita::Node& face_;
  vita::Context& face_ctx_;
  std::string started_;
};

void print_row(const char* name, const vita_bench::Stats& s) {
  std::printf("  %-22s p50 %7.1f ms   p99 %7.1f ms   min %7.1f   max %7.1f\n", name, s.p50 / 1000, s.p99 / 1000,
              s.min / 1000, s.max / 1000);
}

}  // namespace

int main(int argc, char** argv) {
  int lines = 60;
  std::string out = "bench-web-face.json";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      lines = 5;
    } else if (!std::strcmp(argv[i], "--lines") && i + 1 < argc) {
      lines = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) {
      out = argv[++i];
    } else {
      std::fprintf(stderr, "usage: vita_bench_web_face [--quick] [--lines N] [--out FILE]\n");
      return 2;
    }
  }
  if (lines < 1) {
    std::fprintf(stderr, "vita_bench_web_face: --lines must be at least 1\n");
    return 2;
  }
  try {
    vita::core::PluginRegistry registry({VITA_BENCH_REAL_PLUGIN_DIR});
    vita::testing::RecordingContext face_ctx("face");
    auto face = vita::test::configured_node(registry, "actuator.web_face",
                                            {{"port", 0}, {"audio", "host"}, {"idle_motion", false}});
    face->start(face_ctx);
    const auto url = face_ctx.on<vita::msg::Event>("status").at(0).data.at("url").get<std::string>();
    auto tts = vita::test::configured_node(registry, "actuator.tts_flite", json::object());
    ToFace voice(*face, face_ctx);
    tts->start(voice);

    vita::test::Browser browser(VITA_BENCH_SOURCE_DIR "/tests/web_face");
    const int page = browser.open(url);
    browser.wait(page, "window.vitaFace && window.vitaFace.snapshot().connected");

    std::vector<double> caption, to_mouth, to_speech, silence, lateness;
    vita_bench::ForeignLoad foreign;
    for (int i = 0; i < lines; ++i) {
      vita::msg::Utterance u;
      u.text = kLines[i % (sizeof kLines / sizeof *kLines)];
      u.emotion = "calm";
      u.header.wall_ns = vita::wall_now_ns();
      const auto m = u.to_message();
      face->on_message(face_ctx, vita::Input{"utterance", m});
      tts->on_message(voice, vita::Input{"utterance", m});
      const auto metrics =
          browser.wait(page, "(() => { const m = window.vitaFace.snapshot().metrics; return m.length > " +
                                 std::to_string(i) + " ? m[" + std::to_string(i) + "] : null; })()");
      face->on_message(face_ctx, vita::Input{"playback", vita::test::event_message("playback_end",
                                                                                   {{"utterance", voice.speech()}})});
      const auto shown =
          browser.eval(page, "window.vitaFace.snapshot().history.find(h => h.n === " + std::to_string(i + 1) + ")");
      caption.push_back(1000.0 *
                        (shown.at("shown_wall_ms").get<double>() - shown.at("utterance_wall_ms").get<double>()));
      const double utterance = metrics.at("utterance_wall_ms").get<double>();
      const double start = metrics.at("speech_start_wall_ms").get<double>();
      const double mouth = metrics.at("mouth_wall_ms").get<double>();
      const double due_s = metrics.at("viseme_start_s").get<double>();
      // In microseconds, as every vita_bench figure (vita_bench::to_json's keys).
      to_mouth.push_back(1000.0 * (mouth - utterance));
      to_speech.push_back(1000.0 * (start - utterance));
      silence.push_back(1e6 * due_s);
      lateness.push_back(1000.0 * (mouth - (start + due_s * 1000.0)));
    }
    const json machine_load = foreign.finish();
    tts->stop(voice);
    face_ctx.begin_stop();
    face->stop(face_ctx);

    const auto s_caption = vita_bench::summarize(caption);
    const auto s_mouth = vita_bench::summarize(to_mouth), s_speech = vita_bench::summarize(to_speech),
               s_silence = vita_bench::summarize(silence), s_late = vita_bench::summarize(lateness);
    std::printf("web face: a line to the mouth moving in chromium (%d lines, flite slt, headless chromium)\n", lines);
    print_row("utterance_to_caption", s_caption);
    print_row("utterance_to_mouth", s_mouth);
    print_row("utterance_to_speech", s_speech);
    print_row("leading_silence", s_silence);
    print_row("frame_lateness", s_late);
    const json results = {{"web_face",
                           {{"lines", lines},
                            {"utterance_to_caption", vita_bench::to_json(s_caption)},
                            {"utterance_to_mouth", vita_bench::to_json(s_mouth)},
                            {"utterance_to_speech", vita_bench::to_json(s_speech)},
                            {"leading_silence", vita_bench::to_json(s_silence)},
                            {"frame_lateness", vita_bench::to_json(s_late)},
                            {"foreign_load", machine_load},
                            {"online_cpus", vita_bench::online_cpus()}}}};
    std::ofstream f(out);
    f << results.dump(2) << "\n";
    if (!f) throw std::runtime_error("cannot write " + out);
    std::printf("wrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vita_bench_web_face: %s\n", e.what());
    return 1;
  }
  return 0;
}
