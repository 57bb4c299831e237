// Turn latency: from the end of the coachee's speech in the audio to the first sample of the
// robot's reply leaving actuator.speaker, split by stage. Three runs of real pipelines:
//
// 1. offline: the whole spoken session (configs/parts/session-*.toml with the scripted policy
//    and language.template), a simulated coachee speaking with flite into a simulated room at
//    real-time pace, detector.stt_pocketsphinx on the room's audio, detector.vad's end of turn
//    (which waits for the recogniser's final, as in voice-demo.toml), flite and the speaker.
//    The STT stage runs from the end of speech to the publication of the turn's last final.
// 2. streaming: language.openai against a local server speaking the OpenAI protocol
//    (server-sent events) that emits one word every kTokenMs, utility.speech_stream, flite and
//    the speaker: from the first complete sentence's publication to the first sample played.
// 3. barge-in: the coachee speaks over a long robot line with the robot's echo in the room:
//    from the speech onset in the audio to the speaker having stopped.
//
// Times come from the envelopes' steady-clock stamps, written by utility.recorder.
#include "bench.hpp"

#include <vita_test/fake_openai_server.hpp>
#include <vita_test/records.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

namespace vita_bench {

namespace {

using nlohmann::json;

constexpr int kTokenMs = 40;           // the streaming stand-in: 25 words per second
constexpr double kSilenceMs = 1000.0;  // detector.vad's end_of_turn_silence_ms default

std::string src(const std::string& rel) { return std::string(VITA_BENCH_SOURCE_DIR) + "/" + rel; }

// Stream time -> the steady time at which the microphone published the chunk holding it: the
// first moment the pipeline could know that sample.
class MicClock {
 public:
  explicit MicClock(const std::vector<json>& records, const std::string& source) {
    double end_s = 0;
    for (const auto& r : records) {
      if (r["source"] != source) continue;
      end_s += r["body"]["frames"].get<double>() / r["body"]["rate"].get<double>();
      chunks_.emplace_back(end_s, r["t_steady_ns"].get<std::int64_t>());
    }
  }
  std::optional<std::int64_t> published_at(double stream_s) const {
    // A sample at a chunk's very end belongs to that chunk (the sums of chunk lengths carry
    // rounding errors of far less than a microsecond).
    auto it = std::lower_bound(chunks_.begin(), chunks_.end(), std::make_pair(stream_s - 1e-6, std::int64_t{0}));
    if (it == chunks_.end()) return std::nullopt;
    return it->second;
  }

 private:
  std::vector<std::pair<double, std::int64_t>> chunks_;
};

double ms(std::int64_t from, std::int64_t to) { return static_cast<double>(to - from) / 1e6; }

// Milliseconds, to 0.1 ms (the shared to_json names microseconds).
json stats_of(std::vector<double> v) {
  if (v.empty()) return nullptr;
  const Stats s = summarize(v);
  auto r = [](double x) { return std::round(x * 10.0) / 10.0; };
  return {{"n", s.n}, {"p50", r(s.p50)}, {"p90", r(s.p90)}, {"min", r(s.min)}, {"max", r(s.max)}, {"mean", r(s.mean)}};
}

const std::vector<std::string> kAnswers = {
    "I went for a long walk by the river with my sister on Sunday.",
    "It was sunny, and we talked for hours about our childhood.",
    "I felt calm and really happy.",
    "My colleague brought me coffee on Monday.",
    "We laughed a lot at lunch.",
    "I finished a painting I had started months ago.",
    "I am proud of it.",
    "Thank you, this was nice.",
};

std::string offline_pipeline(const fs::path& dir, double speedup) {
  std::ostringstream p;
  p << "include = [\"" << src("configs/parts/session-nodes.toml") << "\", \"" << src("configs/parts/session-tree.toml")
    << "\", \"" << src("configs/language/template.toml") << "\", \"" << src("configs/safety/local.toml") << "\", \""
    << src("configs/policies/scripted.toml") << "\"]\n\n"
    << pipeline_header("bench-turn-offline", "inproc", VITA_PLUGIN_DIR)
    << "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"slt\" }\n"
       "inputs = { utterance = \"tree/say\" }\n\n"
    << "[[node]]\nid = \"robot\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" << (dir / "robot").string()
    << "\" }\ninputs = { audio = { from = \"voice/audio\", queue = 512, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"answers\"\nplugin = \"sensor.text_script\"\ninputs = { next = \"tree/listen\" }\n"
       "[node.params]\ntriggered = true\nlines = [";
  for (const auto& a : kAnswers) p << "\"" << a << "\", ";
  p << "]\n\n"
    << "[[node]]\nid = \"coachee_voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"rms\" }\n"
       "inputs = { text = \"answers/text\" }\n\n"
    << "[[node]]\nid = \"mic\"\nplugin = \"sensor.simulated_microphone\"\nparams = { rate = 16000, noise_db = -60.0, "
       "speedup = "
    << speedup
    << " }\ninputs = { in = { from = \"coachee_voice/audio\", queue = 512, policy = \"block\" } }\n\n"
    // The recogniser before the VAD: the two form a cycle, and the recogniser must stop first.
    << "[[node]]\nid = \"stt\"\nplugin = \"detector.stt_pocketsphinx\"\ninputs = { audio = { from = \"mic/audio\", "
       "queue = 4096, policy = \"block\" }, vad = { from = \"coachee/events\", queue = 256, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { wait_for_transcript_ms = 10000 }\n"
       "inputs = { audio = { from = \"mic/audio\", queue = 256, policy = \"block\" }, text = { from = \"stt/text\", "
       "queue = 256 }, spoken = \"robot/spoken\" }\n\n"
    << "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" << (dir / "rec.jsonl").string()
    << "\" }\ninputs = { in = [{ from = \"mic/audio\", queue = 4096, policy = \"block\" }, \"coachee/end_of_turn\", "
       "\"tree/say\", { from = \"voice/audio\", queue = 4096, policy = \"block\" }, \"robot/events\", "
       "{ from = \"stt/text\", queue = 4096, policy = \"block\" }] }\n";
  return p.str();
}

// The recorder writes messages in the order it takes them from its inputs, which is not the
// order they were published in: it takes one message per input per round, and a recorder
// busy with audio chunks holds several inputs' messages at once. Stages are measured between
// publications, so the scans below go through the records by publication time.
std::vector<json> records_by_publication(const fs::path& file) {
  auto records = vita::test::read_json_lines(file);
  std::stable_sort(records.begin(), records.end(), [](const json& a, const json& b) {
    return a["t_steady_ns"].get<std::int64_t>() < b["t_steady_ns"].get<std::int64_t>();
  });
  return records;
}

json run_offline(const Settings& settings) {
  // Quick runs (the smoke test) let the room run 4x faster: the shape of the result, not its
  // figures.
  const double speedup = settings.quick ? 4.0 : 1.0;
  ScratchDir dir;
  auto runtime = make_runtime(dir.write("offline.toml", offline_pipeline(dir.path(), speedup)),
                              {"session.records=\"" + (dir.path() / "records").string() + "\""});
  runtime->start();
  if (runtime->wait() != vita::core::RunOutcome::tree_success) throw std::runtime_error("offline turn pipeline failed");

  const auto records = records_by_publication(dir.path() / "rec.jsonl");
  const MicClock mic(records, "mic/audio");
  std::vector<json> turns;
  for (const auto& entry : fs::recursive_directory_iterator(dir.path() / "records"))
    if (entry.path().filename() == "turns.jsonl") turns = vita::test::read_json_lines(entry.path());

  std::map<std::string, std::vector<double>> stage;
  json per_turn = json::array();
  std::size_t turn_index = 0;
  std::int64_t t_last_final = 0;  // the recogniser's latest final so far
  std::int64_t t_turn_final = 0;  // ... of the turn being ended
  for (std::size_t i = 0; i < records.size(); ++i) {
    const auto& r = records[i];
    if (r["source"] == "stt/text" && r["body"].value("final", true))
      t_last_final = r["t_steady_ns"].get<std::int64_t>();
    if (r["source"] != "coachee/end_of_turn" || r["body"]["label"] != "end_of_turn") continue;
    const std::size_t k = turn_index++;
    const auto t_eot = r["t_steady_ns"].get<std::int64_t>();
    t_turn_final = t_last_final;
    t_last_final = 0;
    const auto speech_end = mic.published_at(r["body"]["data"]["end_s"].get<double>());
    // The robot's reply: the next line said, its first audio chunk, its first sample played.
    std::int64_t t_say = 0, t_tts = 0, t_play = 0;
    std::string id;
    for (std::size_t j = i + 1; j < records.size() && !t_play; ++j) {
      const auto& q = records[j];
      const auto t = q["t_steady_ns"].get<std::int64_t>();
      if (!t_say && q["source"] == "tree/say") t_say = t;
      if (t_say && !t_tts && q["source"] == "voice/audio" && t >= t_say) {
        t_tts = t;
        id = q["body"].value("utterance", "");
      }
      if (t_tts && q["source"] == "robot/events" && q["body"]["label"] == "playback_start" &&
          q["body"]["data"].value("utterance", "") == id)
        t_play = t;
    }
    if (!speech_end || !t_play || k >= turns.size()) continue;
    const json lat = turns[k].value("latency_ms", json::object());
    auto call = [&](const char* key) {
      return lat.contains(key) && lat[key].is_number() ? lat[key].get<double>() : 0.0;
    };
    const double wait = ms(*speech_end, t_eot) * speedup;  // in audio time, whatever the room's pace
    json t = {{"turn", k},
              {"end_of_turn_wait_ms", wait},
              {"end_of_turn_beyond_threshold_ms", wait - kSilenceMs},
              {"stt_final_ms", t_turn_final ? json(ms(*speech_end, t_turn_final)) : json(nullptr)},
              {"observe_ms", call("observe")},
              {"policy_ms", call("decide")},
              {"generation_ms", call("generate")},
              {"moderation_ms", call("moderate_in") + call("moderate_out")},
              {"tree_other_ms", ms(t_eot, t_say) - call("observe") - call("decide") - call("generate") -
                                    call("moderate_in") - call("moderate_out")},
              {"tts_first_audio_ms", ms(t_say, t_tts)},
              {"speaker_ms", ms(t_tts, t_play)},
              {"after_end_of_turn_ms", ms(t_eot, t_play)}};
    t["beyond_threshold_ms"] = t["end_of_turn_beyond_threshold_ms"].get<double>() + ms(t_eot, t_play);
    // The last answer only ends the episode: the line after it is the closing, not a decided reply.
    t["decided_reply"] = lat.contains("generate");
    per_turn.push_back(t);
    if (!t["decided_reply"].get<bool>()) continue;
    for (const auto& [key, value] : t.items())
      if (value.is_number_float()) stage[key].push_back(value.get<double>());
  }
  json out = {{"speedup", speedup},
              {"silence_threshold_ms", kSilenceMs},
              {"turns", per_turn},
              {"stt", "detector.stt_pocketsphinx; stt_final_ms: end of speech to the turn's last final"}};
  json stages = json::object();
  for (auto& [key, values] : stage) stages[key] = stats_of(values);
  out["stages"] = stages;
  return out;
}

std::string streaming_pipeline(const fs::path& dir, const std::string& base_url, int replies) {
  std::ostringstream p;
  p << pipeline_header("bench-turn-streaming", "inproc", VITA_PLUGIN_DIR, "tick_hz = 50")
    << "[[node]]\nid = \"language\"\nplugin = \"language.openai\"\n[node.params]\nbase_url = \"" << base_url
    << "\"\napi_key_env = \"\"\nexercises_dir = \"" << src("configs/exercises") << "\"\ntimeout_ms = 60000\n\n"
    << "[[node]]\nid = \"safety\"\nplugin = \"moderation.local\"\n\n"
    << "[[node]]\nid = \"stream\"\nplugin = \"utility.speech_stream\"\ninputs = { say = \"tree/say\", sentences = "
       "\"language/sentences\", played = \"speaker/spoken\" }\ncalls = { check = \"safety/check\" }\n\n"
    << "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_flite\"\ninputs = { utterance = \"stream/utterance\" }\n\n"
    << "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { directory = \""
    << (dir / "robot").string()
    << "\" }\ninputs = { audio = { from = \"voice/audio\", queue = 512, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" << (dir / "rec.jsonl").string()
    << "\" }\ninputs = { in = [\"language/sentences\", \"stream/utterance\", { from = \"voice/audio\", queue = 4096, "
       "policy = \"block\" }, \"speaker/events\", \"tree/say\"] }\n\n"
    << "[tree]\nroot = \"replies\"\n[tree.nodes.replies]\ntype = \"Repeat\"\ncount = " << replies
    << "\nchild = \"reply\"\n[tree.nodes.reply]\ntype = \"Sequence\"\nchildren = [\n"
       "  { type = \"CallService\", service = \"language/generate\", deadline_ms = 60000, store = \"line\", body = { "
       "fields = { action = \"follow_up\", exercise = \"savouring\", week = 2, turn = 1, coachee_text = \"I walked by "
       "the river.\", history = [] } } },\n"
       "  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = \"{line.text}\", meta = "
       "\"{line.meta}\" } },\n"
       "  { type = \"WaitMessage\", topic = \"stream/spoken\", since = \"start\", timeout_ms = 60000 },\n]\n";
  return p.str();
}

json run_streaming(const Settings& settings) {
  const int replies = settings.quick ? 2 : 12;
  const std::string reply =
      "That sounds like a lovely afternoon by the river. What made it feel so special for you, and who else was "
      "there with you on that day?";
  vita_test::FakeOpenAiServer server;
  server.on("/v1/chat/completions", [&](const vita_test::RecordedRequest&) {
    auto r = vita_test::FakeOpenAiServer::chat_stream(vita_test::FakeOpenAiServer::word_deltas(reply));
    r.piece_delay = std::chrono::milliseconds(kTokenMs);
    return r;
  });
  ScratchDir dir;
  auto runtime = make_runtime(dir.write("streaming.toml", streaming_pipeline(dir.path(), server.base_url(), replies)));
  runtime->start();
  if (runtime->wait() != vita::core::RunOutcome::tree_success)
    throw std::runtime_error("streaming turn pipeline failed");

  const auto records = records_by_publication(dir.path() / "rec.jsonl");
  std::map<std::string, std::vector<double>> stage;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const auto& r = records[i];
    if (r["source"] != "language/sentences" || r["body"]["meta"].value("index", -1) != 0) continue;
    const auto t_sentence = r["t_steady_ns"].get<std::int64_t>();
    std::int64_t t_checked = 0, t_tts = 0, t_play = 0, t_say = 0;
    std::string line;
    for (std::size_t j = i + 1; j < records.size() && !(t_play && t_say); ++j) {
      const auto& q = records[j];
      const auto t = q["t_steady_ns"].get<std::int64_t>();
      if (!t_checked && q["source"] == "stream/utterance") {
        t_checked = t;
        line = q["body"]["meta"].value("line", "");
      }
      if (t_checked && !t_tts && q["source"] == "voice/audio" && q["body"].value("utterance", "") == line) t_tts = t;
      if (t_tts && !t_play && q["source"] == "speaker/events" && q["body"]["label"] == "playback_start") t_play = t;
      if (!t_say && q["source"] == "tree/say") t_say = t;
    }
    if (!t_play || !t_say) continue;
    stage["moderation_ms"].push_back(ms(t_sentence, t_checked));
    stage["tts_first_audio_ms"].push_back(ms(t_checked, t_tts));
    stage["speaker_ms"].push_back(ms(t_tts, t_play));
    stage["first_audio_after_first_sentence_ms"].push_back(ms(t_sentence, t_play));
    stage["reply_complete_after_first_audio_ms"].push_back(ms(t_play, t_say));
  }
  json stages = json::object();
  for (auto& [key, values] : stage) stages[key] = stats_of(values);
  return {{"token_ms", kTokenMs},
          {"words", vita_test::FakeOpenAiServer::word_deltas(reply).size()},
          {"replies", replies},
          {"stages", stages}};
}

std::string barge_in_pipeline(const fs::path& dir) {
  std::ostringstream p;
  p << pipeline_header("bench-barge-in", "inproc", VITA_PLUGIN_DIR, "tick_hz = 50")
    << "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_flite\"\ninputs = { utterance = \"tree/say\" }\n\n"
    << "[[node]]\nid = \"robot\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" << (dir / "robot").string()
    << "\", realtime = true }\ninputs = { audio = { from = \"voice/audio\", queue = 512, policy = \"block\" }, "
       "control = \"coachee/barge_in\" }\n\n"
    << "[[node]]\nid = \"coachee_voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"rms\" }\n"
       "inputs = { text = \"tree/interrupt\" }\n\n"
    << "[[node]]\nid = \"mic\"\nplugin = \"sensor.simulated_microphone\"\nparams = { noise_db = -60.0, echo_gain_db = "
       "-20.0 }\ninputs = { in = { from = \"coachee_voice/audio\", queue = 512, policy = \"block\" }, "
       "echo = { from = \"robot/played\", queue = 4096, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { echo_gain_db = -16.0 }\n"
       "inputs = { audio = { from = \"mic/audio\", queue = 256, policy = \"block\" }, playback = \"robot/events\", "
       "reference = { from = \"robot/played\", queue = 4096, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" << (dir / "rec.jsonl").string()
    << "\" }\ninputs = { in = [{ from = \"mic/audio\", queue = 4096, policy = \"block\" }, \"coachee/barge_in\", "
       "\"robot/events\"] }\n\n"
    << "[tree]\nroot = \"main\"\n[tree.nodes.main]\ntype = \"Sequence\"\nchildren = [\n"
       "  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = \"Thank you for telling me "
       "about your walk. It sounds like a calm and happy afternoon. What else do you remember?\" } },\n"
       "  { type = \"Wait\", ms = 1500 },\n"
       "  { type = \"Publish\", topic = \"interrupt\", message = \"text\", body = { text = \"Sorry, it was my "
       "birthday.\" } },\n"
       "  { type = \"WaitMessage\", topic = \"robot/spoken\", timeout_ms = 60000 },\n"
       "  { type = \"Wait\", ms = 500 },\n]\n";
  return p.str();
}

json run_barge_in(const Settings& settings) {
  const int runs = settings.quick ? 1 : 6;
  std::vector<double> detect, stop, total;
  int interrupted = 0;
  for (int run = 0; run < runs; ++run) {
    ScratchDir dir;
    auto runtime = make_runtime(dir.write("barge-in.toml", barge_in_pipeline(dir.path())));
    runtime->start();
    if (runtime->wait() != vita::core::RunOutcome::tree_success) throw std::runtime_error("barge-in pipeline failed");
    const auto records = records_by_publication(dir.path() / "rec.jsonl");
    const MicClock mic(records, "mic/audio");
    std::optional<std::int64_t> onset;
    std::int64_t t_detect = 0, t_stop = 0;
    for (const auto& r : records) {
      if (r["source"] == "coachee/barge_in" && !t_detect) {
        t_detect = r["t_steady_ns"].get<std::int64_t>();
        // The onset sample's chunk, the first moment the audio held the coachee's voice.
        onset = mic.published_at(r["body"]["data"]["t_s"].get<double>());
      }
      if (r["source"] == "robot/events" && r["body"]["label"] == "playback_end" &&
          r["body"]["data"].value("interrupted", false))
        t_stop = r["t_steady_ns"].get<std::int64_t>();
    }
    if (!onset || !t_stop) continue;
    ++interrupted;
    detect.push_back(ms(*onset, t_detect));
    stop.push_back(ms(t_detect, t_stop));
    total.push_back(ms(*onset, t_stop));
  }
  return {{"runs", runs},
          {"interrupted", interrupted},
          {"onset_to_detection_ms", stats_of(detect)},
          {"detection_to_stop_ms", stats_of(stop)},
          {"onset_to_stop_ms", stats_of(total)}};
}

void print_stages(const json& stages) {
  for (const auto& [key, s] : stages.items()) {
    if (s.is_null()) continue;
    std::printf("  %-40s %9.1f %9.1f %9.1f\n", key.c_str(), s["p50"].get<double>(), s["p90"].get<double>(),
                s["max"].get<double>());
  }
}

}  // namespace

json run_turn_latency(const Settings& settings) {
  json out;
  std::printf("\n== Turn latency: end of the coachee's speech to the robot's first sample (ms) ==\n");
  std::printf("  %-40s %9s %9s %9s\n", "offline stack, per decided reply", "p50", "p90", "max");
  out["offline"] = run_offline(settings);
  print_stages(out["offline"]["stages"]);
  std::printf("  stt_final: %s\n", out["offline"]["stt"].get<std::string>().c_str());
  std::fflush(stdout);

  std::printf("  %-40s %9s %9s %9s\n", ("streaming stand-in, " + std::to_string(kTokenMs) + " ms/word").c_str(), "p50",
              "p90", "max");
  out["streaming"] = run_streaming(settings);
  print_stages(out["streaming"]["stages"]);
  std::fflush(stdout);

  std::printf("  %-40s %9s %9s %9s\n", "barge-in (echo at -20 dB)", "p50", "p90", "max");
  out["barge_in"] = run_barge_in(settings);
  for (const char* key : {"onset_to_detection_ms", "detection_to_stop_ms", "onset_to_stop_ms"}) {
    const auto& s = out["barge_in"][key];
    if (!s.is_null())
      std::printf("  %-40s %9.1f %9.1f %9.1f\n", key, s["p50"].get<double>(), s["p90"].get<double>(),
                  s["max"].get<double>());
  }
  std::fflush(stdout);
  return out;
}

}  // namespace vita_bench
