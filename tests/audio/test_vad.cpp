// The voice activity detector on signals whose answer is known: tone bursts in noise, hum and
// hiss outside the speech band, gaps shorter and longer than the hang-over, a noise floor that
// steps up, and flite's synthesised speech.
#include "audio_helpers.hpp"

#include <vita_audio/speech_segments.hpp>
#include <vita_audio/vad.hpp>

using audio_test::append;
using audio_test::noise;
using audio_test::sine;
using vita::audio::VadEvent;
using vita::audio::VoiceActivityDetector;

namespace {

constexpr int kRate = 16000;

struct Segment {
  double start_s, end_s;
};

// Runs the detector over `x` in 20 ms chunks and returns the speech segments it reports.
std::vector<Segment> segments_of(const std::vector<float>& x, vita::audio::VadOptions opt = {}, int rate = kRate) {
  VoiceActivityDetector vad(rate, opt);
  std::vector<VadEvent> events;
  const std::size_t chunk = static_cast<std::size_t>(rate / 50);
  for (std::size_t i = 0; i < x.size(); i += chunk)
    vad.process(x.data() + i, std::min(chunk, x.size() - i), nullptr, events);
  vad.finish(events);
  std::vector<Segment> out;
  double start = -1;
  for (const auto& e : events) {
    if (e.type == VadEvent::Type::speech_start) {
      REQUIRE(start < 0);  // starts and ends alternate
      start = e.t_s;
    } else {
      REQUIRE(start >= 0);
      CHECK(e.start_s == start);
      CHECK(e.duration_s == Approx(e.t_s - start));
      out.push_back({start, e.t_s});
      start = -1;
    }
  }
  return out;
}

// Background noise at -50 dBFS with 1 kHz bursts at -20 dBFS (a loud voice over a quiet room).
std::vector<float> bursts(const std::vector<Segment>& at, double total_s) {
  auto x = noise(kRate, total_s, -50.0);
  for (const auto& s : at) {
    audio_test::mix(x, sine(kRate, 1000.0, s.end_s - s.start_s, 0.14), static_cast<std::size_t>(s.start_s * kRate));
  }
  return x;
}

}  // namespace

TEST_CASE("steady noise alone is never speech", "[audio][vad]") {
  CHECK(segments_of(noise(kRate, 6.0, -50.0)).empty());
  CHECK(segments_of(noise(kRate, 6.0, -30.0, 11)).empty());
  CHECK(segments_of(audio_test::silence(kRate, 3.0)).empty());
}

TEST_CASE("tone bursts in noise are found with their onsets and ends", "[audio][vad]") {
  const std::vector<Segment> truth = {{1.0, 1.5}, {2.5, 3.5}, {4.5, 6.0}};
  const auto found = segments_of(bursts(truth, 7.5));
  REQUIRE(found.size() == truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i) {
    INFO("burst " << i);
    // Frame resolution is 20 ms.
    CHECK(found[i].start_s == Approx(truth[i].start_s).margin(0.021));
    CHECK(found[i].end_s == Approx(truth[i].end_s).margin(0.021));
  }
}

TEST_CASE("gaps shorter than the hang-over do not split speech, longer ones do", "[audio][vad]") {
  vita::audio::VadOptions opt;
  opt.hangover_ms = 300;
  // 150 ms gap: one segment.
  CHECK(segments_of(bursts({{1.0, 1.6}, {1.75, 2.4}}, 4.0), opt).size() == 1);
  // 600 ms gap: two.
  const auto two = segments_of(bursts({{1.0, 1.6}, {2.2, 2.8}}, 4.5), opt);
  REQUIRE(two.size() == 2);
  CHECK(two[0].end_s == Approx(1.6).margin(0.021));
  CHECK(two[1].start_s == Approx(2.2).margin(0.021));
}

TEST_CASE("a burst shorter than the onset time is not speech", "[audio][vad]") {
  vita::audio::VadOptions opt;
  opt.onset_ms = 100;
  CHECK(segments_of(bursts({{1.0, 1.06}}, 2.5), opt).empty());
  CHECK(segments_of(bursts({{1.0, 1.2}}, 2.5), opt).size() == 1);
}

TEST_CASE("loud hum and hiss outside the speech band are not speech", "[audio][vad]") {
  auto hum = noise(kRate, 2.0, -60.0);
  append(hum, sine(kRate, 60.0, 2.0, 0.5));  // mains hum at -9 dBFS
  append(hum, noise(kRate, 1.0, -60.0, 5));
  CHECK(segments_of(hum).empty());

  // Hiss above 6 kHz: white noise through a steep high-pass.
  auto hiss_raw = noise(kRate, 2.0, -20.0, 9);
  auto hp1 = vita::audio::Biquad::high_pass(kRate, 6000.0), hp2 = hp1, hp3 = hp1, hp4 = hp1;
  for (auto& s : hiss_raw) s = static_cast<float>(hp4.step(hp3.step(hp2.step(hp1.step(s)))));
  auto hiss = noise(kRate, 2.0, -60.0);
  append(hiss, hiss_raw);
  CHECK(segments_of(hiss).empty());
  // The same level of white noise does count: most of its energy is in the band.
  auto white = noise(kRate, 2.0, -60.0);
  append(white, noise(kRate, 1.0, -20.0, 9));
  CHECK(segments_of(white).size() == 1);
}

TEST_CASE("the noise floor adapts to a lasting rise in the noise", "[audio][vad]") {
  // Quiet, then a fan switches on 20 dB louder and stays on; later someone speaks over it.
  auto x = noise(kRate, 3.0, -60.0, 1);
  append(x, noise(kRate, 12.0, -40.0, 2));
  audio_test::mix(x, sine(kRate, 700.0, 1.0, 0.1), static_cast<std::size_t>(11.0 * kRate));
  const auto found = segments_of(x);
  // The step itself may look like speech until the floor's window has passed it, but no
  // longer; afterwards only the voice is found.
  REQUIRE(!found.empty());
  for (std::size_t i = 0; i + 1 < found.size(); ++i) CHECK(found[i].end_s < 3.0 + 3.0 + 0.4);
  CHECK(found.back().start_s == Approx(11.0).margin(0.021));
  CHECK(found.back().end_s == Approx(12.0).margin(0.021));
}

TEST_CASE("the VAD finds flite's speech and measures its duration", "[audio][vad][flite]") {
  audio_test::TempDir dir;
  const std::vector<std::string> sentences = {
      "I went for a long walk by the river with my sister on Sunday.",
      "My colleague brought me coffee on Monday, and we laughed a lot.",
      "I finished a painting I had started months ago.",
  };
  for (const auto& voice : {"slt", "rms", "awb", "kal"}) {
    for (std::size_t i = 0; i < sentences.size(); ++i) {
      INFO(voice << ": " << sentences[i]);
      const auto said = audio_test::flite_say(dir / "s.wav", sentences[i], voice);
      REQUIRE(said.rate >= 8000);
      // Room noise under the voice, and a second of it before and after.
      auto x = noise(said.rate, 1.0, -60.0, 3);
      append(x, said.samples);
      append(x, noise(said.rate, 1.0, -60.0, 4));
      audio_test::mix(x, noise(said.rate, static_cast<double>(x.size()) / said.rate, -60.0, 5));
      const auto truth = audio_test::loud_span(said.samples, said.rate);
      const auto found = segments_of(x, {}, said.rate);
      REQUIRE(found.size() == 1);  // pauses between words stay inside the hang-over
      const double truth_s = truth.end_s - truth.start_s;
      CHECK(found[0].end_s - found[0].start_s == Approx(truth_s).epsilon(0.10));
      CHECK(found[0].start_s == Approx(1.0 + truth.start_s).margin(0.1));
    }
  }
}

TEST_CASE("settled_s never passes an event still to come, and never goes back", "[audio][vad]") {
  // Bursts with gaps shorter and longer than the hang-over, fed in uneven chunks: after each
  // chunk, every event that follows must be dated at or after the settled time reported then.
  const auto x = bursts({{1.0, 1.6}, {1.75, 2.4}, {3.5, 4.0}, {5.0, 5.03}}, 6.5);
  VoiceActivityDetector vad(kRate);
  std::vector<VadEvent> events;
  std::vector<std::pair<std::size_t, double>> settled;  // (events seen so far, settled_s then)
  double previous = -1, in_speech_advance = 0;
  for (std::size_t i = 0, chunk = 37; i < x.size(); i += chunk, chunk = chunk * 7 % 613 + 1) {
    const bool was_speaking = vad.in_speech();
    const double before = vad.settled_s();
    vad.process(x.data() + i, std::min(chunk, x.size() - i), nullptr, events);
    CHECK(vad.settled_s() >= previous);
    CHECK(vad.settled_s() <= vad.now_s());
    if (was_speaking && vad.in_speech()) in_speech_advance += vad.settled_s() - before;
    previous = vad.settled_s();
    settled.emplace_back(events.size(), previous);
  }
  vad.finish(events);
  REQUIRE(events.size() == 4);  // the 150 ms gap is inside the hang-over, the 30 ms blip is no onset
  for (const auto& [seen, t] : settled)
    for (std::size_t k = seen; k < events.size(); ++k) CHECK(events[k].t_s >= t - 1e-9);
  // While speech goes on the settled time keeps up with it (not stuck at the onset).
  CHECK(in_speech_advance > 1.0);
}

TEST_CASE("a segment queue learns from settled marks how far an open segment may be decoded", "[audio][vad][stt]") {
  vita::audio::SegmentQueue q;
  CHECK_FALSE(q.vad_settles());
  q.on_vad_event("speech_start", 1.0, 1.0, 9.0);
  q.on_vad_event("settled", 1.8, 1.8, 9.0);
  q.on_vad_event("settled", 1.5, 1.5, 9.0);  // never back
  CHECK(q.vad_settles());
  CHECK(q.settled_s() == Approx(1.8));
  REQUIRE(!q.empty());
  CHECK_FALSE(q.front().end_s);  // the audio received (9 s) does not end it
  q.on_vad_event("speech_end", 2.2, 1.0, 9.0);
  REQUIRE(q.front().end_s);
  CHECK(*q.front().end_s == Approx(2.2));
  CHECK_FALSE(q.vad_ended());
  q.on_vad_event("settled", 9.0, 9.0, 9.0, true);
  CHECK(q.vad_ended());
}
