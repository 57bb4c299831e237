// detector.speech_features through its real library (PluginRegistry -> create_node ->
// configure -> on_message), with a Context that keeps what it publishes: message orders the
// bus can produce but a pipeline test cannot force.
#include "signals.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>
#include <vita/node.hpp>
#include <vita/testing.hpp>

#include <vita_audio/stream_marks.hpp>
#include <vita_speech/egemaps.hpp>

#include <catch2/catch.hpp>

using nlohmann::json;

namespace {

class FeaturesNode {
 public:
  explicit FeaturesNode(json params = json::object()) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    lib_ = registry.load("detector.speech_features");
    for (const auto& spec : lib_->contract().params)
      if (!params.contains(spec.name) && !spec.required()) params[spec.name] = spec.default_value;
    node_ = lib_->create_node();
    node_->configure(vita::Params(params));
    node_->start(ctx);
  }
  void audio(const std::vector<float>& interleaved, int rate, int channels, bool end = false) {
    vita::msg::AudioChunk c;
    c.rate = rate;
    c.channels = channels;
    c.samples = interleaved;
    auto m = c.to_message();
    vita::audio::write_mark(m, vita::audio::StreamMark{end, ""});
    node_->on_message(ctx, vita::Input{"audio", m, 0});
  }
  void turn(double start_s, double end_s) {
    vita::msg::Event e;
    e.label = "end_of_turn";
    e.data = {{"start_s", start_s}, {"end_s", end_s}, {"speech_s", end_s - start_s}};
    node_->on_message(ctx, vita::Input{"turns", e.to_message(), 0});
  }
  // detector.vad's end_of_input, which follows its last turn.
  void end_of_input() {
    vita::msg::Event e;
    e.label = "end_of_input";
    node_->on_message(ctx, vita::Input{"turns", e.to_message(), 0});
  }
  void stop() { node_->stop(ctx); }
  std::vector<json> turns() const { return labelled("speech_features"); }
  std::vector<json> labelled(const std::string& label) const {
    std::vector<json> out;
    for (const auto& m : ctx.on("turn")) {
      const auto e = vita::msg::Event::from_message(m);
      if (e.label == label) out.push_back(e.data);
    }
    return out;
  }
  std::vector<std::string> turn_labels() const {
    std::vector<std::string> out;
    for (const auto& m : ctx.on("turn")) out.push_back(vita::msg::Event::from_message(m).label);
    return out;
  }
  vita::testing::RecordingContext ctx{"features"};

 private:
  std::shared_ptr<const vita::core::PluginLibrary> lib_;
  std::shared_ptr<vita::Node> node_;
};

std::vector<float> stereo(const std::vector<float>& mono) {
  std::vector<float> out;
  for (float s : mono) {
    out.push_back(s);
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST_CASE("detector.speech_features: 48 kHz stereo in, 16 kHz frames out, pitch right", "[speech_features][node]") {
  FeaturesNode node;
  const auto tone = speech_test::tone(220.0, 2.0, 0.3, 48000);
  for (std::size_t i = 0; i < tone.size(); i += 960) {  // 20 ms chunks
    const std::vector<float> part(tone.begin() + static_cast<std::ptrdiff_t>(i),
                                  tone.begin() + static_cast<std::ptrdiff_t>(std::min(i + 960, tone.size())));
    node.audio(stereo(part), 48000, 2, i + 960 >= tone.size());
  }
  const auto frames = node.ctx.on("frames");
  CHECK(std::abs(static_cast<long>(frames.size()) - 195) <= 1);  // 2 s at 16 kHz: (32000 - 960) / 160 + 1
  const auto f = vita::msg::FeatureVector::from_message(frames[100]);
  REQUIRE(f.names.size() == 26);
  CHECK(f.names[0] == "frameTime");
  CHECK(f.values[0] == Approx(1.0));
  CHECK(f.names[11] == "F0semitoneFrom27.5Hz_sma3nz");
  CHECK(f.values[11] == Approx(36.0).margin(0.05));
  const auto seconds = node.ctx.on("seconds");
  REQUIRE(seconds.size() == 2);
  const auto s = vita::msg::FeatureVector::from_message(seconds[1]);
  CHECK(s.names[3] == "Loudness_sma3");
  CHECK(s.values[1] == 95.0);         // frames 100..194
  CHECK(s.values[2] == Approx(1.0));  // all voiced
}

TEST_CASE("detector.speech_features: a turn that arrives before its audio waits for the frames",
          "[speech_features][node]") {
  FeaturesNode node;
  node.turn(0.2, 0.8);
  const auto tone = speech_test::tone(150.0, 0.5, 0.3);
  node.audio(tone, 16000, 1);
  CHECK(node.turns().empty());  // frames reach 0.44 s only
  node.audio(speech_test::tone(150.0, 0.7, 0.3), 16000, 1);
  const auto turns = node.turns();
  REQUIRE(turns.size() == 1);
  CHECK(turns[0]["turn"] == 1);
  CHECK(turns[0]["frames"] == 61);  // frame centres 0.20 .. 0.80 s
  CHECK(turns[0]["features"]["F0semitoneFrom27.5Hz_sma3nz_amean"].get<double>() ==
        Approx(12.0 * std::log2(150.0 / 27.5)).margin(0.05));
  CHECK(turns[0]["features"]["voicedFraction"].get<double>() == Approx(1.0));
}

TEST_CASE("detector.speech_features: after the end mark a late turn is summarised at once, later audio ignored",
          "[speech_features][node]") {
  FeaturesNode node;
  const auto tone = speech_test::tone(200.0, 1.0, 0.3);
  node.audio(tone, 16000, 1, true);
  const auto frames = node.ctx.on("frames").size();
  // The VAD's turn ends at the audio's end, past the last complete 60 ms frame.
  node.turn(0.1, 1.0);
  const auto turns = node.turns();
  REQUIRE(turns.size() == 1);
  CHECK(turns[0]["end_s"] == 1.0);
  CHECK(turns[0]["frames"].get<int>() > 80);
  node.audio(tone, 16000, 1);
  CHECK(node.ctx.on("frames").size() == frames);
  node.stop();
  CHECK(node.turns().size() == 1);
}

TEST_CASE("detector.speech_features: at stop, the last frame, second and waiting turns come out",
          "[speech_features][node]") {
  FeaturesNode node(json{{"publish_frames", false}});
  node.audio(speech_test::tone(200.0, 1.5, 0.3), 16000, 1);
  node.turn(1.0, 1.6);
  CHECK(node.turns().empty());
  CHECK(node.ctx.on("seconds").size() == 1);
  node.stop();
  CHECK(node.ctx.on("frames").empty());
  CHECK(node.ctx.on("seconds").size() == 2);
  REQUIRE(node.turns().size() == 1);
}

TEST_CASE(
    "detector.speech_features: after the audio's end and the VAD's end_of_input, end_of_input follows the last turn",
    "[speech_features][node][end_of_stream]") {
  SECTION("the VAD's end comes after the audio's") {
    FeaturesNode node(json{{"publish_frames", false}});
    node.audio(speech_test::tone(200.0, 1.5, 0.3), 16000, 1, true);
    CHECK(node.ctx.on("seconds").size() == 2);  // the last, partial second at the end mark
    node.turn(0.5, 1.5);                        // a turn ending at the audio's end
    CHECK(node.turn_labels() == std::vector<std::string>{"speech_features"});
    node.end_of_input();
    CHECK(node.turn_labels() == std::vector<std::string>{"speech_features", "end_of_input"});
    CHECK(node.labelled("end_of_input")[0]["turns"] == 1);
    node.stop();
    CHECK(node.turn_labels().size() == 2);  // passed on once
  }
  SECTION("the VAD's end comes before the audio has been analysed: the turn and the end wait for it") {
    FeaturesNode node(json{{"publish_frames", false}});
    node.audio(speech_test::tone(200.0, 1.0, 0.3), 16000, 1);
    node.turn(0.5, 1.5);
    node.end_of_input();
    CHECK(node.turn_labels().empty());
    node.audio(speech_test::tone(200.0, 0.5, 0.3), 16000, 1, true);
    CHECK(node.turn_labels() == std::vector<std::string>{"speech_features", "end_of_input"});
  }
}
