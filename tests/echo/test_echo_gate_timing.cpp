// detector.vad's echo gate when the robot's played signal (the reference) and the microphone
// reach the detector out of step, as they do on a busy machine: the reference is a stream of
// small chunks (one per speaker tick), and behind the microphone's chunks in the detector's
// queue it can fall hundreds of milliseconds behind the audio it is the echo of. The gate
// must judge each microphone chunk against what had been played when the chunk was heard.
// The node's handlers are called directly, with the stamps the bus would give the messages.
#include "../audio/audio_helpers.hpp"

#include <vita_audio/stream_marks.hpp>
#include <vita_test/plugin_node.hpp>

#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <functional>
#include <optional>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

constexpr int kRate = 16000;
constexpr std::size_t kChunk = kRate / 50;  // 20 ms, the microphone's and the speaker's
constexpr std::int64_t kChunkNs = 20'000'000;
constexpr std::size_t kDelay = kRate * 120 / 1000;  // loudspeaker to microphone

struct Gate {
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx;
  std::int64_t t0 = vita::steady_now_ns();
  double echo_db;

  // A room whose echo comes back at `room_echo_db` relative to what was played; the detector
  // has the coupling as a lab measures it, within 3 dB.
  explicit Gate(double room_echo_db, json params = json::object()) : echo_db(room_echo_db) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    params["echo_gain_db"] = room_echo_db + 3.0;
    node = vita::test::configured_node(registry, "detector.vad", params);
    node->start(ctx);
  }
  void send(const std::string& port, vita::Message m, std::int64_t stamp_ns) {
    m.header.steady_ns = stamp_ns;
    m.header.source = port == "audio" ? "mic/audio" : port == "reference" ? "robot/played" : "robot/events";
    node->on_message(ctx, vita::Input{port, m});
  }
  void event(const std::string& label, std::int64_t stamp_ns) {
    vita::msg::Event e;
    e.label = label;
    send("playback", e.to_message(), stamp_ns);
  }
  // Chunk `k` of `x` (zeros past its end), published when its last sample was heard/played; the
  // microphone's chunks from an echo canceller carry the canceller's `coupling_db`.
  void chunk(const std::string& port, const std::vector<float>& x, std::size_t k,
             std::optional<double> coupling_db = std::nullopt) {
    vita::msg::AudioChunk c;
    c.rate = kRate;
    c.channels = 1;
    c.samples.assign(kChunk, 0.0f);
    for (std::size_t i = 0; i < kChunk && k * kChunk + i < x.size(); ++i) c.samples[i] = x[k * kChunk + i];
    vita::Message m = c.to_message();
    if (coupling_db) m.body.edit()["coupling_db"] = *coupling_db;
    send(port, std::move(m), t0 + static_cast<std::int64_t>(k + 1) * kChunkNs);
  }
  std::vector<json> published(const std::string& port, const std::string& label) const {
    std::vector<json> out;
    for (const auto& [p, m] : ctx.published)
      if (p == port && vita::msg::Event::from_message(m).label == label)
        out.push_back(vita::msg::Event::from_message(m).data);
    return out;
  }
};

// The robot says `played` (from the room's start); the microphone hears its echo, 120 ms later
// at the room's level, plus `coachee` and the room's noise. The reference reaches the detector `lag`
// chunks behind the microphone's chunks; the robot's playback_end after its last sample.
void play_room(Gate& g, const std::vector<float>& played, const std::vector<float>& coachee, std::size_t lag) {
  const std::size_t heard = std::max(played.size() + kDelay, coachee.size());
  auto mic = audio_test::noise(kRate, static_cast<double>(heard) / kRate + 3.0, -60.0);
  audio_test::mix(mic, coachee);
  std::vector<float> echo(played.size());
  const double gain = std::pow(10.0, g.echo_db / 20.0);
  for (std::size_t i = 0; i < played.size(); ++i) echo[i] = static_cast<float>(played[i] * gain);
  audio_test::mix(mic, echo, kDelay);
  const std::size_t played_chunks = (played.size() + kChunk - 1) / kChunk, mic_chunks = mic.size() / kChunk;
  g.event("playback_start", g.t0);
  std::size_t sent = 0;  // reference chunks
  bool ended = false;
  for (std::size_t k = 0; k < mic_chunks; ++k) {
    g.chunk("audio", mic, k);
    for (; sent < played_chunks && sent + lag <= k; ++sent) g.chunk("reference", played, sent);
    if (sent == played_chunks && !ended) {
      g.event("playback_end", g.t0 + static_cast<std::int64_t>(played_chunks) * kChunkNs);
      ended = true;
    }
  }
}

TempDir& speech_dir() {
  static TempDir dir;
  return dir;
}
std::vector<float> say(const std::string& name, const std::string& text, const std::string& voice) {
  const auto s = audio_test::flite_say(speech_dir().path() / (name + ".wav"), text, voice);
  REQUIRE(s.rate == kRate);
  return s.samples;
}

// The loudest 20 ms of a signal, in dB.
double loudest_db(const std::vector<float>& x) {
  double most = 0;
  for (std::size_t i = 0; i + kChunk <= x.size(); i += kChunk) {
    double e = 0;
    for (std::size_t j = i; j < i + kChunk; ++j) e += static_cast<double>(x[j]) * x[j];
    most = std::max(most, e / kChunk);
  }
  return 10.0 * std::log10(most + 1e-20);
}

}  // namespace

// A loud echo, -10 dB (a robot whose microphones are not cancelling its loudspeaker well).
TEST_CASE("echo gate: the robot's echo is no speech when the reference comes 300 ms behind the microphone",
          "[echo][vad]") {
  const auto line = say("line", "It is good to see you again. Tell me about something nice from your week.", "slt");
  for (std::size_t lag : {0, 5, 15}) {
    INFO("reference " << lag * 20 << " ms behind");
    Gate g(-10.0);
    play_room(g, line, {}, lag);
    CHECK(g.published("barge_in", "barge_in").empty());
    CHECK(g.published("events", "speech_start").empty());
  }
}

TEST_CASE("echo gate: a coachee speaking over the robot is heard when the reference comes 300 ms behind",
          "[echo][vad]") {
  const auto line = say("line", "It is good to see you again. Tell me about something nice from your week.", "slt");
  auto coachee = audio_test::silence(kRate, 1.5);
  audio_test::append(coachee, say("interruption", "Sorry, can I say something first?", "awb"));
  const double onset_s = audio_test::loud_span(coachee, kRate).start_s;
  for (std::size_t lag : {0, 15}) {
    INFO("reference " << lag * 20 << " ms behind");
    Gate g(-20.0);  // sensor.simulated_microphone's default room
    play_room(g, line, coachee, lag);
    // (The robot here goes on speaking: each phrase of the coachee's is a barge-in.)
    const auto barge_ins = g.published("barge_in", "barge_in");
    REQUIRE(!barge_ins.empty());
    CHECK(barge_ins[0]["t_s"].get<double>() == Approx(onset_s).margin(0.3));
  }
}

TEST_CASE("echo gate: a barge-in too short to be a turn does not mark the next turn as a barge-in", "[echo][vad]") {
  const auto line = say("line", "It is good to see you again. Tell me about something nice from your week.", "slt");
  // A cough over the robot (120 ms, loud), then, after the line, the coachee's answer.
  auto coachee = audio_test::silence(kRate, 1.0);
  audio_test::append(coachee, audio_test::sine(kRate, 400.0, 0.12, 0.6));
  audio_test::append(coachee, audio_test::silence(kRate, static_cast<double>(line.size()) / kRate + 0.5));
  audio_test::append(coachee, say("answer", "I went to the lake with my friends.", "awb"));
  Gate g(-20.0);
  play_room(g, line, coachee, 0);
  REQUIRE(g.published("barge_in", "barge_in").size() == 1);  // the cough, over the robot
  const auto turns = g.published("end_of_turn", "end_of_turn");
  REQUIRE(turns.size() == 1);  // the cough was too short to be one
  CHECK(turns[0]["barge_in"] == false);
  CHECK(turns[0]["speech_s"].get<double>() > 1.0);
}

TEST_CASE("echo gate: a coachee who answers right after the robot's line has ended is no barge-in", "[echo][vad]") {
  const auto line = say("line", "What made that moment special for you?", "slt");
  // The answer's file starts at the last played sample; its voice, after flite's own leading
  // silence, about 200 ms later: people often answer that fast, inside the echo tail.
  auto coachee = audio_test::silence(kRate, static_cast<double>(line.size()) / kRate);
  audio_test::append(coachee, say("quick", "My sister came to visit us.", "awb"));
  Gate g(-20.0);
  play_room(g, line, coachee, 0);
  CHECK(g.published("barge_in", "barge_in").empty());
  const auto turns = g.published("end_of_turn", "end_of_turn");
  REQUIRE(turns.size() == 1);
  CHECK(turns[0]["barge_in"] == false);
}

// Behind an echo canceller (utility.echo_canceller's `audio`): each cleaned microphone chunk
// comes with the canceller's echo_left_db, and holds the coachee plus the echo the canceller
// left, `left_db(t)` relative to what was played, t seconds into the line. A line's first words
// cancel poorly (here -5 dB for its first half second of voice); then the filter catches up
// (-35 dB), and the coachee cuts in 100 ms later, 15 dB under the robot's loudest. The gate is
// the loudest played within the window plus the canceller's latest word: the word of each played
// chunk, kept with its level, once held the poorly cancelled onset as the gate for a window after
// it, and the coachee was heard 450 ms late.
TEST_CASE("echo gate: behind a canceller, the gate comes down as soon as the canceller's echo left does",
          "[echo][vad][aec]") {
  const auto line = say("line", "It is good to see you again. Tell me about something nice from your week.", "slt");
  const double voice_s = audio_test::loud_span(line, kRate).start_s;
  const double caught_up_s = voice_s + 0.5;
  const auto left_db = [&](double t_s) { return t_s < caught_up_s ? -5.0 : -35.0; };
  auto voice = say("interruption", "Sorry, can I say something first?", "awb");
  const double scale = std::pow(10.0, (loudest_db(line) - 15.0 - loudest_db(voice)) / 20.0);
  for (auto& v : voice) v = static_cast<float>(v * scale);
  // Their voice (after flite's leading silence) from 100 ms after the filter caught up.
  const double onset_s = caught_up_s + 0.1;
  const auto cut_in = static_cast<std::size_t>((onset_s - audio_test::loud_span(voice, kRate).start_s) * kRate);

  auto mic = audio_test::noise(kRate, static_cast<double>(line.size() + kDelay) / kRate + 1.0, -70.0);
  audio_test::mix(mic, voice, cut_in);
  for (std::size_t i = 0; i < line.size(); ++i) {
    const double t_s = static_cast<double>(i + kDelay) / kRate;  // when its echo is heard
    mic[i + kDelay] += static_cast<float>(line[i] * std::pow(10.0, left_db(t_s) / 20.0));
  }
  Gate g(-20.0);  // its configured coupling is the canceller's to replace
  g.event("playback_start", g.t0);
  const std::size_t played_chunks = (line.size() + kChunk - 1) / kChunk;
  for (std::size_t k = 0; k < mic.size() / kChunk; ++k) {
    g.chunk("audio", mic, k, left_db(static_cast<double>((k + 1) * kChunk) / kRate));
    if (k < played_chunks) g.chunk("reference", line, k);
    if (k + 1 == played_chunks) g.event("playback_end", g.t0 + static_cast<std::int64_t>(played_chunks) * kChunkNs);
  }
  const auto barge_ins = g.published("barge_in", "barge_in");
  REQUIRE(!barge_ins.empty());
  INFO("the coachee's voice from " << onset_s << " s; the filter caught up at " << caught_up_s << " s");
  CHECK(barge_ins[0]["t_s"].get<double>() == Approx(onset_s).margin(0.1));
  CHECK(barge_ins[0]["coupling_db"].get<double>() == Approx(-35.0));
}

// What a canceller leaves of the robot's voice over the gate for a moment is shorter than a
// syllable: a line's first syllable, cancelled poorly before the filter has caught up with a
// shifted echo path. The canceller cannot know it (it says the echo left is -30 dB of what was
// played, and 100 ms of it come back at -14). Behind a canceller, speech must stand over the
// gate for canceller_onset_ms (120 ms), so that burst opens no barge-in; with 60 ms it did (in
// replays of session traces, most of the speech started on the robot's voice at a 6 dB gate).
// A coachee who then speaks 12 dB over the echo left (their loudest 6 dB over the gate) is heard
// from their first syllable, and decided on within 120 ms and a frame of it.
TEST_CASE("echo gate: behind a canceller, echo left over the gate for less than a syllable opens no barge-in",
          "[echo][vad][aec]") {
  const auto line =
      say("burst-line", "Good morning. Let us look back at the week you have had, one day at a time.", "slt");
  const auto voice_at = audio_test::loud_span(line, kRate).start_s;
  const double burst_from_s = voice_at + static_cast<double>(kDelay) / kRate + 0.02, burst_s = 0.1;
  const double coupling_db = -30.0;
  const auto left_db = [&](double heard_s) {
    return heard_s >= burst_from_s && heard_s < burst_from_s + burst_s ? -14.0 : coupling_db;
  };
  auto mic = audio_test::noise(kRate, static_cast<double>(line.size() + kDelay) / kRate + 1.5, -70.0);
  for (std::size_t i = 0; i < line.size(); ++i) {
    const double heard_s = static_cast<double>(i + kDelay) / kRate;
    mic[i + kDelay] += static_cast<float>(line[i] * std::pow(10.0, left_db(heard_s) / 20.0));
  }
  // The coachee, 2.5 s into the line, at the loudest played plus the coupling plus 12 dB.
  auto voice = say("burst-coachee", "Sorry, can I say something first?", "awb");
  const double scale = std::pow(10.0, (loudest_db(line) + coupling_db + 12.0 - loudest_db(voice)) / 20.0);
  for (auto& v : voice) v = static_cast<float>(v * scale);
  const double coachee_s = voice_at + 2.5;
  audio_test::mix(mic, voice,
                  static_cast<std::size_t>((coachee_s - audio_test::loud_span(voice, kRate).start_s) * kRate));

  Gate g(-20.0, json{{"publish_frames", true}});
  g.event("playback_start", g.t0);
  const std::size_t played_chunks = (line.size() + kChunk - 1) / kChunk;
  for (std::size_t k = 0; k < mic.size() / kChunk; ++k) {
    g.chunk("audio", mic, k, coupling_db);
    if (k < played_chunks) g.chunk("reference", line, k);
    if (k + 1 == played_chunks) g.event("playback_end", g.t0 + static_cast<std::int64_t>(played_chunks) * kChunkNs);
  }
  // The burst did stand over the gate, for longer than the 60 ms onset of a level gate.
  int burst_over = 0;
  double coachee_over_s = -1;
  for (const auto& [port, m] : g.ctx.published) {
    if (port != "frames") continue;
    const auto f = vita::msg::FeatureVector::from_message(m);
    const double t_s = f.values[0], energy_db = f.values[1], gate_db = f.values[5];
    if (energy_db <= gate_db) continue;
    if (t_s >= burst_from_s - 0.02 && t_s < burst_from_s + burst_s) ++burst_over;
    if (t_s >= coachee_s - 0.1 && coachee_over_s < 0) coachee_over_s = t_s;
  }
  INFO("the burst from " << burst_from_s << " s; the coachee from " << coachee_s << " s, over the gate from "
                         << coachee_over_s << " s");
  CHECK(burst_over >= 4);
  const auto barge_ins = g.published("barge_in", "barge_in");
  REQUIRE(barge_ins.size() == 1);
  CHECK(coachee_over_s == Approx(coachee_s).margin(0.05));
  CHECK(barge_ins[0]["t_s"].get<double>() == Approx(coachee_s).margin(0.15));
  CHECK(barge_ins[0]["detected_s"].get<double>() - barge_ins[0]["t_s"].get<double>() <= 0.14 + 1e-9);
}
