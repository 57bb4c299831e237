// `vita transcribe`: the transcript of a recording, by the same plugins a spoken session uses
// (sensor.audio_file -> detector.vad -> a recogniser), in a generated pipeline whose recorder
// keeps the recogniser's finals and the VAD's speech segments; the figures are read from there.
#include "common.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>

namespace vita::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* kTranscribeHelp = R"(vita transcribe FILE.wav [--backend pocketsphinx|openai] [--json] [options]

Transcribes a recording (WAV, FLAC, anything libsndfile reads) offline with PocketSphinx, or
with an OpenAI-compatible /v1/audio/transcriptions server. The speech is found by detector.vad
and each speech segment is transcribed, as in a spoken session; the file is read as fast as
the recogniser goes. The end of the file ends the last segment, however little silence
follows the speech (none at all, or a file cut in the middle of a word): its words come as
soon as the file has been read.

  --backend NAME    pocketsphinx (default: offline, detector.stt_pocketsphinx) or openai
                    (detector.stt_openai)
  --json            print JSON: text, confidence, words [{word, start_s, end_s, confidence}],
                    segments [{text, start_s, end_s, confidence, end_of_stream}], speech_s,
                    silence_s, audio_s (end_of_stream: the file ended before the segment's
                    speech and post-roll did, and its end flushed the recogniser)
  --silence-ms MS   silence that ends a speech segment's turn (default 1000, detector.vad)
  --url URL         openai: the server's base URL (default https://api.openai.com/v1)
  --model NAME      openai: the model (default whisper-1)
  --api-key-env VAR openai: the environment variable holding the key (default OPENAI_API_KEY)

Without --json it prints the transcript, then one line with the speech and silence measured
from the audio. Times are seconds from the start of the file.

Exit codes: 0 transcribed, 1 the file or the recogniser failed (a node abandoned at its stop
deadline included: it is named), 2 usage, 128+N stopped by signal N (SIGINT 130, SIGTERM 143,
SIGHUP 129).
)";

struct Options {
  fs::path file;
  std::string backend = "pocketsphinx", silence_ms = "1000";
  std::string url, model, key_env;
  bool json = false;
};

std::string recogniser_node(const Options& o) {
  std::string node = "[[node]]\nid = \"stt\"\nplugin = \"detector.stt_" + o.backend + "\"\n";
  if (o.backend == "openai") {
    std::string params;
    auto add = [&](const char* key, const std::string& value) {
      if (value.empty()) return;
      params += (params.empty() ? "" : ", ") + std::string(key) + " = " + toml_string(value);
    };
    add("base_url", o.url);
    add("model", o.model);
    add("api_key_env", o.key_env);
    if (!params.empty()) node += "params = { " + params + " }\n";
  }
  return node +
         "inputs = { audio = { from = \"mic/audio\", queue = 100000, policy = \"block\" }, "
         "vad = { from = \"vad/events\", queue = 10000, policy = \"block\" } }\n\n";
}

// The recogniser is listed before the VAD (they form a cycle; see detector.stt_pocketsphinx's
// README), and the run ends on the VAD's end_of_input, after the last segment's words.
std::string pipeline(const Options& o, const fs::path& record) {
  return "[pipeline]\nname = \"transcribe\"\nlog_level = \"warn\"\ntick_hz = 50\n\n"
         "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\n"
         "params = { file = " +
         toml_string(o.file.string()) + ", realtime = false, stop_at_end = false }\n\n" + recogniser_node(o) +
         "[[node]]\nid = \"vad\"\nplugin = \"detector.vad\"\n"
         "params = { end_of_turn_silence_ms = " +
         o.silence_ms +
         ", wait_for_transcript_ms = 60000 }\n"
         "inputs = { audio = { from = \"mic/audio\", queue = 64, policy = \"block\" }, text = \"stt/text\" }\n\n"
         "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = " +
         toml_string(record.string()) +
         " }\ninputs = { in = [{ from = \"stt/transcripts\", queue = 10000, policy = \"block\" }, "
         "{ from = \"vad/events\", queue = 10000, policy = \"block\" }, "
         "{ from = \"vad/end_of_turn\", queue = 10000, policy = \"block\" }] }\n\n"
         "[tree]\nroot = \"listen\"\n\n[tree.nodes.listen]\ntype = \"WaitMessage\"\ntopic = \"vad/end_of_turn\"\n"
         "match = { label = \"end_of_input\" }\ntimeout_ms = 86400000\n";
}

// What the recorder kept, summed up.
json summarise(const fs::path& record) {
  json segments = json::array(), words = json::array();
  std::string text;
  double speech_s = 0, audio_s = 0, confidence_sum = 0;
  std::size_t confidence_n = 0;
  std::ifstream in(record);
  for (std::string line; std::getline(in, line);) {
    const json r = json::parse(line);
    const json& body = r["body"];
    if (r["type"] == "record") {
      const json& f = body["fields"];
      const std::string t = f.value("text", "");
      if (!t.empty()) text += (text.empty() ? "" : " ") + t;
      segments.push_back({{"text", t},
                          {"start_s", f.value("start_s", 0.0)},
                          {"end_s", f.value("end_s", 0.0)},
                          {"confidence", f.value("confidence", 0.0)},
                          {"end_of_stream", f.value("end_of_stream", false)}});
      for (const auto& w : f.value("words", json::array())) {
        words.push_back(w);
        if (w.contains("confidence")) {
          confidence_sum += w["confidence"].get<double>();
          ++confidence_n;
        }
      }
    } else if (r["type"] == "event") {
      const std::string label = body.value("label", "");
      const json data = body.value("data", json::object());
      if (label == "speech_end") speech_s += data.value("duration_s", 0.0);
      if (label == "end_of_input") audio_s = data.value("t_s", 0.0);
    }
  }
  return {{"text", text},
          {"confidence", confidence_n ? confidence_sum / static_cast<double>(confidence_n) : 0.0},
          {"words", std::move(words)},
          {"segments", std::move(segments)},
          {"speech_s", speech_s},
          {"silence_s", std::max(0.0, audio_s - speech_s)},
          {"audio_s", audio_s}};
}

int cmd_transcribe(const Args& args) {
  Options o;
  bool have_file = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--json") {
      o.json = true;
    } else if (a == "--backend" || a == "--silence-ms" || a == "--url" || a == "--model" || a == "--api-key-env") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kTranscribeHelp);
      const std::string& v = args[++i];
      (a == "--backend"      ? o.backend
       : a == "--silence-ms" ? o.silence_ms
       : a == "--url"        ? o.url
       : a == "--model"      ? o.model
                             : o.key_env) = v;
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kTranscribeHelp);
    } else if (!have_file) {
      o.file = a;
      have_file = true;
    } else {
      return usage_error("vita transcribe takes one file, got also " + a, kTranscribeHelp);
    }
  }
  if (!have_file) return usage_error("vita transcribe needs the recording to transcribe", kTranscribeHelp);
  if (o.backend != "pocketsphinx" && o.backend != "openai")
    return usage_error("--backend is pocketsphinx or openai, got '" + o.backend + "'", kTranscribeHelp);
  if (o.backend != "openai" && !(o.url.empty() && o.model.empty() && o.key_env.empty()))
    return usage_error("--url, --model and --api-key-env are for --backend openai", kTranscribeHelp);
  long long silence = 0;
  if (!parse_int(o.silence_ms, silence) || silence < 1 || silence > 10000)
    return usage_error("--silence-ms takes a whole number of milliseconds, 1 to 10000, got '" + o.silence_ms + "'",
                       kTranscribeHelp);
  std::error_code ec;
  if (!fs::is_regular_file(o.file, ec)) {
    std::cerr << "vita transcribe: " << o.file.string() << ": no such file\n";
    return kInvalid;
  }
  o.file = fs::absolute(o.file);

  const ScratchDir scratch("vita-transcribe");
  const fs::path record = scratch.path / "transcript.jsonl";
  const fs::path file = scratch.path / "transcribe.toml";
  std::ofstream(file) << pipeline(o, record);
  if (const int status = run_generated_pipeline(file, "vita transcribe: " + o.file.string()); status != kOk)
    return status;
  const json result = summarise(record);
  if (o.json) {
    std::cout << result.dump(2) << "\n";
  } else {
    std::cout << result["text"].get<std::string>() << "\n"
              << std::fixed << std::setprecision(2) << "speech " << result["speech_s"].get<double>() << " s, silence "
              << result["silence_s"].get<double>() << " s of " << result["audio_s"].get<double>() << " s; confidence "
              << result["confidence"].get<double>() << "\n";
  }
  return kOk;
}

const CommandRegistration registration({"transcribe",
                                        "vita transcribe FILE.wav [--backend pocketsphinx|openai] [--json]",
                                        kTranscribeHelp, &cmd_transcribe, true});

}  // namespace
}  // namespace vita::cli
