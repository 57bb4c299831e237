// The echo canceller on its own (vita_audio/echo_canceller.hpp): how much of the echo it removes
// once it has converged (echo return loss enhancement, ERLE), and that the coachee speaking over
// the robot neither teaches it their voice nor is cancelled. On voices and a room the canceller
// was not tuned on: flite's rms and kal (the sessions in tests/echo/ use slt and awb), through a
// room made here (another delay, a random exponentially decaying tail), at +10 dB coupling (the
// echo louder than what was played: a loud loudspeaker beside the microphone).
#include "../audio/audio_helpers.hpp"

#include <vita_audio/echo_canceller.hpp>
#include <vita_audio/played_position.hpp>

#include <optional>
#include <random>

using audio_test::TempDir;

namespace {

constexpr int kRate = 16000;

// A room's echo path: `delay_ms` of nothing (the sound card and the air), a direct sound, and
// a reverberant tail of random reflections decaying by 60 dB in rt60_ms; scaled so that the
// echo of white noise is `coupling_db` relative to it.
std::vector<float> room_response(double delay_ms, double rt60_ms, double length_ms, double coupling_db, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> reflection(0.0, 1.0);
  const auto delay = static_cast<std::size_t>(delay_ms * kRate / 1000);
  std::vector<double> h(static_cast<std::size_t>(length_ms * kRate / 1000), 0.0);
  h[delay] = 1.0;
  for (std::size_t i = delay + 40; i < h.size(); ++i) {
    const double t = static_cast<double>(i - delay) / kRate;
    h[i] = 0.08 * reflection(gen) * std::pow(10.0, -3.0 * t / (rt60_ms / 1000));
  }
  double e = 0;
  for (double v : h) e += v * v;
  const double scale = std::pow(10.0, coupling_db / 20) / std::sqrt(e);
  std::vector<float> out(h.size());
  for (std::size_t i = 0; i < h.size(); ++i) out[i] = static_cast<float>(h[i] * scale);
  return out;
}

std::vector<float> convolve(const std::vector<float>& x, const std::vector<float>& h) {
  std::vector<float> y(x.size(), 0.0f);
  for (std::size_t k = 0; k < h.size(); ++k) {
    if (h[k] == 0.0f) continue;
    for (std::size_t i = k; i < x.size(); ++i) y[i] += h[k] * x[i - k];
  }
  return y;
}

std::vector<float> say(const TempDir& dir, const std::string& voice, const std::vector<std::string>& lines) {
  std::vector<float> out;
  int n = 0;
  for (const auto& line : lines) {
    const auto s = audio_test::flite_say(dir.path() / (voice + std::to_string(++n) + ".wav"), line, voice);
    REQUIRE(s.rate == kRate);
    audio_test::append(out, s.samples);
    audio_test::append(out, audio_test::silence(kRate, 0.3));
  }
  return out;
}

// The canceller over whole signals, block by block.
std::vector<float> cancel(vita::audio::EchoCanceller& aec, const std::vector<float>& mic,
                          const std::vector<float>& reference) {
  std::vector<float> out(mic.size(), 0.0f);
  const std::size_t b = aec.block();
  for (std::size_t i = 0; i + b <= mic.size(); i += b) aec.process(&mic[i], &reference[i], &out[i]);
  return out;
}

double energy(const std::vector<float>& x, std::size_t from, std::size_t to) {
  double s = 0;
  for (std::size_t i = from; i < std::min(to, x.size()); ++i) s += static_cast<double>(x[i]) * x[i];
  return s;
}

double ratio_db(double a, double b) { return 10.0 * std::log10((a + 1e-20) / (b + 1e-20)); }

std::vector<float> minus(const std::vector<float>& a, const std::vector<float>& b) {
  std::vector<float> d(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) d[i] = a[i] - b[i];
  return d;
}

const std::vector<std::string> kRobot = {
    "Good morning. Let us look back at the week you have had, one day at a time.",
    "Which moment of the week made you feel proud of yourself, even a little?",
    "That sounds like it mattered to you. What did you do right after that?",
    "Many people find that small routines carry them through a busy week.",
    "Before we finish, is there one thing you would like to do differently next week?",
};

}  // namespace

TEST_CASE("echo canceller: after convergence it removes most of a loud echo of a voice it was not tuned on",
          "[echo][aec][flite]") {
  TempDir dir;
  const auto far = say(dir, "rms", kRobot);
  const auto h = room_response(70, 300, 200, 10.0, 3);
  const auto echo = convolve(far, h);
  auto mic = echo;
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, -65.0, 11));
  vita::audio::EchoCancellerOptions opt;
  opt.suppress = false;  // the filter alone
  vita::audio::EchoCanceller aec(kRate, 160, opt);
  const auto out = cancel(aec, mic, far);
  // After the first two lines (about 8 s of speech): the rest, where the robot speaks.
  const std::size_t from = mic.size() * 2 / 5;
  const double erle = ratio_db(energy(mic, from, mic.size()), energy(out, from, mic.size()));
  INFO("ERLE " << erle << " dB, the canceller's own estimate " << aec.state().erle_db << " dB");
  CHECK(erle > 20.0);
  CHECK(aec.state().converged);
}

// An echo path that changes (the robot's loudspeaker moved, a sound server restarted with
// smaller buffers: here the echo comes 60 ms sooner, in another room) must be learnt again. The
// normalised LMS filter with its step control took the change for double talk and hardly
// learnt: ERLE 0 to 1 dB over the rest of the signal.
TEST_CASE("echo canceller: an echo path that comes 60 ms nearer is learnt again", "[echo][aec][flite]") {
  TempDir dir;
  const auto far = say(dir, "rms", kRobot);
  const std::size_t half = far.size() / 2;
  auto mic = convolve(far, room_response(110, 300, 250, 10.0, 21));
  const auto nearer = convolve(far, room_response(50, 300, 250, 10.0, 22));
  std::copy(nearer.begin() + static_cast<std::ptrdiff_t>(half), nearer.end(),
            mic.begin() + static_cast<std::ptrdiff_t>(half));
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, -65.0, 23));
  vita::audio::EchoCancellerOptions opt;
  opt.suppress = false;
  vita::audio::EchoCanceller aec(kRate, 160, opt);
  const auto out = cancel(aec, mic, far);
  // The first half's last third, and the second half after its first third.
  const double erle_before = ratio_db(energy(mic, half * 2 / 3, half), energy(out, half * 2 / 3, half));
  const std::size_t settled = half + (far.size() - half) / 3;
  const double erle_after = ratio_db(energy(mic, settled, far.size()), energy(out, settled, far.size()));
  INFO("ERLE before the change " << erle_before << " dB, after " << erle_after << " dB");
  CHECK(erle_before > 20.0);
  CHECK(erle_after > 15.0);
}

TEST_CASE("echo canceller: the coachee speaking over the robot is kept and does not make the filter diverge",
          "[echo][aec][flite]") {
  TempDir dir;
  const auto far = say(dir, "rms", kRobot);
  const auto h = room_response(90, 400, 220, 10.0, 5);
  const auto echo = convolve(far, h);
  // The coachee (kal) talks over the robot's third and fourth lines, 10 dB under its echo.
  const auto near_voice = say(dir, "kal16",
                              {"I went to the market with my sister and we bought flowers for the table.",
                               "Then we cooked dinner together and talked about our mother."});
  std::vector<float> near(echo.size(), 0.0f);
  const std::size_t at = echo.size() / 2;
  audio_test::mix(near, near_voice, at);
  const std::size_t near_end = std::min(echo.size(), at + near_voice.size());
  const double echo_db = ratio_db(energy(echo, at, near_end), 1.0);
  const double near_db = ratio_db(energy(near, at, near_end), 1.0);
  for (auto& v : near) v *= static_cast<float>(std::pow(10.0, (echo_db - near_db - 10.0) / 20.0));
  auto mic = echo;
  audio_test::mix(mic, near);
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, -65.0, 13));

  vita::audio::EchoCancellerOptions opt;
  opt.suppress = false;
  vita::audio::EchoCanceller aec(kRate, 160, opt);
  const auto out = cancel(aec, mic, far);
  // What is left of the echo in the output: the output less the coachee's voice.
  const auto residual_echo = minus(out, near);
  const double before = ratio_db(energy(echo, at / 2, at), energy(residual_echo, at / 2, at));
  const double during = ratio_db(energy(echo, at, near_end), energy(residual_echo, at, near_end));
  const double after = ratio_db(energy(echo, near_end, echo.size()), energy(residual_echo, near_end, echo.size()));
  // The coachee's voice comes through: what the output has besides it is far below it.
  const double kept = ratio_db(energy(near, at, near_end), energy(residual_echo, at, near_end));
  INFO("ERLE before " << before << " dB, during double talk " << during << " dB, after " << after
                      << " dB; coachee over residual " << kept << " dB; foreground updates "
                      << aec.state().foreground_updates << ", background resets " << aec.state().background_resets);
  CHECK(before > 15.0);
  CHECK(during > 15.0);
  CHECK(after > 15.0);
  CHECK(kept > 5.0);
}

TEST_CASE(
    "echo canceller: with the suppressor the echo left is far under what was played, and never under the room's noise",
    "[echo][aec][flite]") {
  TempDir dir;
  const auto far = say(dir, "rms", {kRobot[0], kRobot[1]});
  const auto h = room_response(110, 500, 400, 10.0, 7);
  auto mic = convolve(far, h);
  const double noise_db = -55.0;
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, noise_db, 17));
  vita::audio::EchoCanceller aec(kRate, 160, {});
  const auto out = cancel(aec, mic, far);
  // Every 20 ms of the output, from the first word on, measured as detector.vad's echo gate
  // does: against the loudest 20 ms the robot played in the last 300 ms. The echo left is
  // the coupling the gate behind the canceller must allow for.
  const std::size_t w = kRate / 50;
  const auto level = [&](const std::vector<float>& x, std::size_t i) {
    return ratio_db(energy(x, i, i + w) / static_cast<double>(w), 1.0);
  };
  double coupling = -1e9, lowest = 1e9, worst_s = 0;
  for (std::size_t i = 0; i + w <= mic.size(); i += w) {
    double played = -1e9;
    for (std::size_t j = i >= 15 * w ? i - 15 * w : 0; j <= i; j += w) played = std::max(played, level(far, j));
    // Frames a voice detector could take for speech (10 dB over the room's noise) while the robot speaks.
    if (played > -60 && level(out, i) > noise_db + 10 && level(out, i) - played > coupling) {
      coupling = level(out, i) - played;
      worst_s = static_cast<double>(i) / kRate;
    }
    lowest = std::min(lowest, level(out, i) - noise_db);
  }
  INFO("the echo left: " << coupling << " dB relative to what was played (at its most " << worst_s
                         << " s in); lowest output over the noise " << lowest << " dB");
  CHECK(coupling < -10.0);
  CHECK(lowest > -6.0);
}

// A canceller that starts while the robot is already speaking (its node restarted, or the robot
// greeting as the microphone opens) has heard no block without the robot, so it knows nothing of
// the room's noise, under which the suppressor never goes. It once took that noise as unbounded
// and held every gain at 1 until the robot's first pause of the filter's span (600 ms): over the
// three lines here, with 0.3 s between them, the suppressor did nothing at all.
TEST_CASE("echo canceller: started while the robot speaks, the suppressor works before the robot's first pause",
          "[echo][aec][flite]") {
  TempDir dir;
  auto far = say(dir, "rms", {kRobot[1], kRobot[2], kRobot[3]});
  // From the robot's first sound on (flite's output begins with a little silence).
  const auto first = std::find_if(far.begin(), far.end(), [](float v) { return std::abs(v) > 1e-3f; });
  far.erase(far.begin(), first);
  auto mic = convolve(far, room_response(80, 400, 250, 10.0, 41));
  const double noise_db = -55.0;
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, noise_db, 43));
  // Block by block: up to the robot's first pause (the first block the canceller finds it silent),
  // the blocks after the filter counts as converged.
  vita::audio::EchoCanceller aec(kRate, 160, {});
  vita::audio::EchoCancellerOptions filter_only;
  filter_only.suppress = false;
  vita::audio::EchoCanceller linear(kRate, 160, filter_only);
  std::vector<float> out(160), filtered(160);
  double with_suppressor = 0, filter_alone = 0, converged_s = -1, pause_s = -1;
  for (std::size_t i = 0; i + 160 <= mic.size() && pause_s < 0; i += 160) {
    aec.process(&mic[i], &far[i], out.data());
    linear.process(&mic[i], &far[i], filtered.data());
    if (!aec.state().reference_active) pause_s = static_cast<double>(i) / kRate;
    if (!aec.state().converged) continue;
    if (converged_s < 0) converged_s = static_cast<double>(i) / kRate;
    with_suppressor += energy(out, 0, out.size());
    filter_alone += energy(filtered, 0, filtered.size());
  }
  const double suppressed_db = ratio_db(with_suppressor, filter_alone);
  INFO("converged at " << converged_s << " s, the robot's first pause at " << pause_s
                       << " s; the suppressor took the filter's residual down by " << -suppressed_db << " dB");
  REQUIRE(converged_s >= 0);
  REQUIRE((pause_s < 0 || pause_s - converged_s > 1.0));
  CHECK(suppressed_db < -6.0);
}

// A livelier room: the loudspeaker 200 ms away (a sound server's buffers) and 0.6 s of
// reverberation, so the echo goes on for some 700 ms after the sound was played. In the pause
// after a sentence the microphone hears only the room's tail; with a 400 ms filter the part of it
// past the filter was left, 25 to 30 dB under the loudest words, where the gate behind (the
// loudest played of the last 480 ms, plus echo_left_db, plus 6 dB) expected 30 or more. In whole
// sessions in such a room that tail opened false barge-ins, most often after "grateful for." in
// the closing line. The default filter covers it: no 120 ms of the tail in a row stand over the
// gate (detector.vad's onset behind a canceller, canceller_onset_ms).
TEST_CASE("echo canceller: at the default filter, a room's tail 200 ms away with rt60 600 ms stays under the gate",
          "[echo][aec][flite]") {
  TempDir dir;
  const auto far = say(dir, "kal16", {kRobot[0], kRobot[2], kRobot[3], kRobot[4]});
  auto mic = convolve(far, room_response(200, 600, 900, 5.0, 51));
  const double noise_db = -60.0;
  audio_test::mix(mic, audio_test::noise(kRate, static_cast<double>(mic.size()) / kRate, noise_db, 53));
  vita::audio::EchoCanceller aec(kRate, 160, {});
  // Every 20 ms of the output, as detector.vad's gate behind the canceller judges it: a frame
  // the voice detector could take for speech (10 dB over the room's noise) that stands over the
  // loudest 20 ms played in the last 480 ms plus the canceller's echo_left_db plus 6 dB; six such
  // frames in a row would start speech.
  const std::size_t w = kRate / 50;
  const auto level = [&](const std::vector<float>& x, std::size_t i) {
    return ratio_db(energy(x, i, i + w) / static_cast<double>(w), 1.0);
  };
  std::vector<float> out(mic.size(), 0.0f);
  int passed = 0, run = 0, longest = 0;
  double worst = -1e9, worst_s = 0;
  for (std::size_t i = 0; i + w <= mic.size(); i += w) {
    aec.process(&mic[i], &far[i], &out[i]);
    aec.process(&mic[i + w / 2], &far[i + w / 2], &out[i + w / 2]);
    // The output is one block late: the frame that has just come out whole is the one before.
    if (i < w || !aec.state().converged) continue;
    const std::size_t frame = i - w;
    double played = -1e9;
    for (std::size_t j = frame >= 24 * w ? frame - 24 * w : 0; j <= frame; j += w)
      played = std::max(played, level(far, j));
    const double over = played < -60 || level(out, frame) < noise_db + 10
                            ? -1e9
                            : level(out, frame) - (played + aec.echo_left_db() + 6.0);
    if (over > worst) {
      worst = over;
      worst_s = static_cast<double>(frame) / kRate;
    }
    run = over > 0 ? run + 1 : 0;
    longest = std::max(longest, run);
    if (over > 0) ++passed;
  }
  INFO("frames over the gate: " << passed << ", at most " << longest << " in a row; the nearest to it " << worst
                                << " dB from it, " << worst_s << " s in; filter " << aec.partitions() << " partitions");
  CHECK(longest < 6);
}

// Where each played chunk goes on the microphone's clock (vita_audio/played_position.hpp), as
// actuator.speaker sends them: a chunk per tick while it plays, small ones as a line's audio
// trickles in, and a pause while a sentence is still being synthesised. The rule once let a
// chunk follow on from the previous one even when its stamp put it up to 20 ms later, so each
// such pause moved the rest of the line earlier than it was played; the canceller then took
// those samples for ones already heard and dropped them (in a session's trace, every other
// 10 ms of the reference was missing, and the filter cancelled 4 dB instead of 20).
TEST_CASE("echo canceller: played chunks follow on from each other, but a pause of the speaker is kept",
          "[echo][aec]") {
  const auto rule = vita::audio::played_placement(kRate);  // 20 ms early, 2 ms late
  std::optional<std::int64_t> end;
  const auto place = [&](std::int64_t stamp_end, std::int64_t frames) {
    const std::int64_t at = vita::audio::place_played(stamp_end, frames, end, rule);
    end = at + frames;
    return at;
  };
  // A line's first chunk goes where its stamp says; the next, stamped 1 ms late, follows on.
  CHECK(place(16000, 160) == 15840);
  CHECK(place(16176, 160) == 16000);
  // Stamped 10 ms early (the speaker got to it late, after a burst): it still follows on.
  CHECK(place(16160, 160) == 16160);
  // A pause of 10 ms (160 frames), then 16 frames: they were played after the pause, where the
  // stamp says, not at the end of the chunk before.
  CHECK(place(16320 + 160 + 16, 16) == 16480);
  // Far earlier than the end (another line that overlaps): where its stamp says.
  CHECK(place(10000, 160) == 9840);
  // The first chunk of a line has no previous end.
  end.reset();
  CHECK(place(50000, 320) == 49680);
}
