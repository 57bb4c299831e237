// Real-time factors of the audio DSP on one core: the voice activity detector (detector.vad),
// the resampler (sensor.audio_file, actuator.tts_flite) and the eGeMAPS descriptors with their
// summaries (detector.speech_features). CPU time of this thread divided
// by the duration of the audio processed, so other processes on a shared machine inflate the
// figure less than wall time would (both are reported).
#include "bench.hpp"

#include <vita_audio/echo_canceller.hpp>
#include <vita_audio/resampler.hpp>
#include <vita_audio/vad.hpp>
#include <vita_speech/egemaps.hpp>
#include <vita_speech/summary.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <optional>
#include <random>

namespace vita_bench {

namespace {

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) / 1e9;
}

double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Speech-like test audio: room noise with syllable-rate bursts of a harmonic tone, so the VAD
// goes through onsets, hang-overs and ends as it does on speech.
std::vector<float> speechlike(int rate, double seconds) {
  std::mt19937 gen(42);
  std::normal_distribution<double> noise(0.0, 0.003);
  std::vector<float> x(static_cast<std::size_t>(seconds * rate));
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / rate;
    const double phrase = std::fmod(t, 4.0) < 2.5 ? 1.0 : 0.0;  // 2.5 s of talk, 1.5 s pause
    const double syllable = 0.5 + 0.5 * std::sin(2.0 * 3.14159265358979 * 4.0 * t);
    double voiced = 0;
    for (int h = 1; h <= 8; ++h) voiced += std::sin(2.0 * 3.14159265358979 * 140.0 * h * t) / h;
    x[i] = static_cast<float>(noise(gen) + 0.1 * phrase * syllable * voiced);
  }
  return x;
}

struct Rtf {
  double cpu = 0, wall = 0;
};

template <typename Fn>
Rtf measure(double audio_s, int repeats, Fn&& run) {
  const double c0 = thread_cpu_s(), w0 = wall_s();
  for (int i = 0; i < repeats; ++i) run();
  return {(thread_cpu_s() - c0) / (audio_s * repeats), (wall_s() - w0) / (audio_s * repeats)};
}

}  // namespace

nlohmann::json run_audio_dsp(const Settings& settings) {
  const double seconds = settings.quick ? 5.0 : 60.0;
  const int repeats = settings.quick ? 1 : 5;
  nlohmann::json out = {{"audio_s", seconds},
                        {"repeats", repeats},
                        {"vad", nlohmann::json::array()},
                        {"resampler", nlohmann::json::array()},
                        {"speech_features", nlohmann::json::array()},
                        {"echo_canceller", nlohmann::json::array()}};
  std::printf("\n== Audio DSP: real-time factor on one core (CPU time / audio time) ==\n");
  std::printf("  %-34s %12s %12s\n", "stage", "rtf cpu", "rtf wall");

  for (const int frame_ms : {10, 20, 30}) {
    const int rate = 16000;
    const auto x = speechlike(rate, seconds);
    std::size_t events_seen = 0;
    const auto rtf = measure(seconds, repeats, [&] {
      vita::audio::VadOptions opt;
      opt.frame_ms = frame_ms;
      vita::audio::VoiceActivityDetector vad(rate, opt);
      std::vector<vita::audio::VadEvent> events;
      for (std::size_t i = 0; i < x.size(); i += 320)
        vad.process(x.data() + i, std::min<std::size_t>(320, x.size() - i), nullptr, events);
      vad.finish(events);
      events_seen = events.size();
    });
    std::printf("  vad 16 kHz, %2d ms frames            %12.5f %12.5f   (%zu events)\n", frame_ms, rtf.cpu, rtf.wall,
                events_seen);
    out["vad"].push_back({{"rate", rate},
                          {"frame_ms", frame_ms},
                          {"rtf_cpu", rtf.cpu},
                          {"rtf_wall", rtf.wall},
                          {"events", events_seen}});
  }

  for (const auto& [in_rate, out_rate] :
       {std::pair{44100, 16000}, std::pair{48000, 16000}, std::pair{16000, 48000}, std::pair{22050, 16000}}) {
    const auto x = speechlike(in_rate, seconds);
    std::size_t produced = 0;
    const auto rtf = measure(seconds, repeats, [&] {
      vita::audio::Resampler r(in_rate, out_rate, 1);
      std::vector<float> y;
      y.reserve(static_cast<std::size_t>(r.output_frames_for(static_cast<std::int64_t>(x.size()))));
      const std::size_t chunk = static_cast<std::size_t>(in_rate / 50);
      for (std::size_t i = 0; i < x.size(); i += chunk) r.process(x.data() + i, std::min(chunk, x.size() - i), y);
      r.flush(y);
      produced = y.size();
    });
    char label[64];
    std::snprintf(label, sizeof label, "resample %d -> %d Hz", in_rate, out_rate);
    std::printf("  %-34s %12.5f %12.5f\n", label, rtf.cpu, rtf.wall);
    out["resampler"].push_back({{"in_rate", in_rate},
                                {"out_rate", out_rate},
                                {"rtf_cpu", rtf.cpu},
                                {"rtf_wall", rtf.wall},
                                {"frames_out", produced}});
  }

  // detector.speech_features' work per chunk: (resampling,) the 25 LLDs per 10 ms frame, the
  // per-second summaries and the history kept for turn summaries; publishing is not included.
  for (const int in_rate : {16000, 48000}) {
    const auto x = speechlike(in_rate, seconds);
    std::size_t frames_out = 0, voiced = 0;
    const auto rtf = measure(seconds, repeats, [&] {
      std::optional<vita::audio::Resampler> resampler;
      if (in_rate != vita::speech::kRate) resampler.emplace(in_rate, vita::speech::kRate, 1);
      vita::speech::LldExtractor extractor;
      vita::speech::SecondSummarizer summarizer;
      std::vector<vita::speech::LldFrame> frames, history;
      std::vector<vita::speech::SecondSummary> summaries;
      std::vector<float> y;
      const std::size_t chunk = static_cast<std::size_t>(in_rate / 50);
      frames_out = voiced = 0;
      for (std::size_t i = 0; i <= x.size(); i += chunk) {
        y.clear();
        if (i < x.size()) {
          const std::size_t n = std::min(chunk, x.size() - i);
          if (resampler) resampler->process(x.data() + i, n, y);
          else y.assign(x.begin() + static_cast<std::ptrdiff_t>(i), x.begin() + static_cast<std::ptrdiff_t>(i + n));
        }
        frames.clear();
        extractor.process(y.data(), y.size(), frames);
        if (i + chunk > x.size()) extractor.finish(frames);
        for (const auto& f : frames) {
          summarizer.add(f, summaries);
          history.push_back(f);
          voiced += f.voiced ? 1 : 0;
        }
        frames_out += frames.size();
      }
      summarizer.finish(summaries);
    });
    char label[64];
    std::snprintf(label, sizeof label, "speech features %d Hz in", in_rate);
    std::printf("  %-34s %12.5f %12.5f   (%zu frames, %zu voiced)\n", label, rtf.cpu, rtf.wall, frames_out, voiced);
    out["speech_features"].push_back({{"in_rate", in_rate},
                                      {"rtf_cpu", rtf.cpu},
                                      {"rtf_wall", rtf.wall},
                                      {"frames", frames_out},
                                      {"voiced_frames", voiced}});
  }

  // utility.echo_canceller's work per 20 ms chunk (two 10 ms blocks): the speech-like signal
  // through a room (150 ms to the loudspeaker's direct sound, then a random tail decaying by
  // 60 dB in 400 ms, +10 dB coupling), CPU time per chunk, and the ERLE of the filter alone over
  // the second half, at filters of 200 to 800 ms; then the default filter with the residual echo
  // suppressor (bin by bin), as the plugin runs it (its "ERLE" then counts the suppression too).
  const double default_ms = vita::audio::EchoCancellerOptions{}.filter_ms;
  const std::vector<std::pair<double, bool>> cases = {
      {200.0, false}, {400.0, false}, {600.0, false}, {800.0, false}, {default_ms, true}};
  for (const auto& [filter_ms, suppress] : cases) {
    const int rate = 16000;
    const auto far = speechlike(rate, seconds);
    std::mt19937 gen(5);
    std::normal_distribution<double> reflection(0.0, 1.0);
    std::vector<float> h(static_cast<std::size_t>(0.35 * rate), 0.0f);
    const std::size_t delay = static_cast<std::size_t>(0.15 * rate);
    h[delay] = 3.0f;
    for (std::size_t i = delay + 40; i < h.size(); ++i)
      h[i] = static_cast<float>(0.25 * reflection(gen) *
                                std::pow(10.0, -3.0 * static_cast<double>(i - delay) / rate / 0.4));
    std::vector<float> mic(far.size(), 0.0f);
    for (std::size_t k = 0; k < h.size(); ++k)
      if (h[k] != 0.0f)
        for (std::size_t i = k; i < far.size(); ++i) mic[i] += h[k] * far[i - k];
    vita::audio::EchoCancellerOptions opt;
    opt.filter_ms = filter_ms;
    opt.suppress = suppress;
    vita::audio::EchoCanceller aec(rate, 160, opt);
    std::vector<float> cleaned(mic.size(), 0.0f);
    std::vector<double> chunk_us;
    const std::size_t chunk = 320;
    for (std::size_t i = 0; i + chunk <= mic.size(); i += chunk) {
      const double t0 = thread_cpu_us();
      aec.process(&mic[i], &far[i], &cleaned[i]);
      aec.process(&mic[i + 160], &far[i + 160], &cleaned[i + 160]);
      chunk_us.push_back(thread_cpu_us() - t0);
    }
    double in = 0, left = 0;
    for (std::size_t i = mic.size() / 2; i < mic.size(); ++i) {
      in += static_cast<double>(mic[i]) * mic[i];
      left += static_cast<double>(cleaned[i]) * cleaned[i];
    }
    const double erle = 10.0 * std::log10(in / std::max(left, 1e-20));
    const Stats st = summarize(chunk_us);
    std::printf("  echo canceller %4.0f ms filter%s p50 %7.1f us  p99 %7.1f us per 20 ms chunk, ERLE %.1f dB\n",
                filter_ms, suppress ? " + suppressor" : "             ", st.p50, st.p99, erle);
    out["echo_canceller"].push_back({{"rate", rate},
                                     {"filter_ms", filter_ms},
                                     {"suppress", suppress},
                                     {"partitions", aec.partitions()},
                                     {"chunk_ms", 20},
                                     {"cpu_us_per_chunk", to_json(st)},
                                     {"erle_db", erle}});
  }
  return out;
}

}  // namespace vita_bench
