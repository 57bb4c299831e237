// actuator.tts_flite as a session uses it: a tree says coaching lines, the TTS speaks them into
// actuator.speaker (WAV files), a recorder keeps the timestamps. Per voice: the time from the
// line's publication to its first audio chunk (what a listener waits for) and the real-time
// factor of the whole line (from publication to the last chunk, over the audio's duration).
#include "bench.hpp"

#include <fstream>
#include <map>
#include <sstream>

namespace vita_bench {

namespace {

const std::vector<std::string> kLines = {
    "Hello! It is good to see you again.",
    "What went well for you this week?",
    "That sounds like a lovely walk with your sister. How did you feel afterwards?",
    "It seems that spending time outdoors gives you energy. What else did you notice?",
    "Thank you for sharing that. Let us think about another good moment from your week.",
    "You mentioned feeling proud. What did you do that made you proud?",
};

std::string tts_pipeline(const fs::path& dir, const std::string& voice, int repeats) {
  std::ostringstream p;
  p << pipeline_header("bench-tts", "inproc", VITA_PLUGIN_DIR, "tick_hz = 50")
    << "[[node]]\nid = \"tts\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"" << voice
    << "\" }\ninputs = { utterance = \"tree/say\" }\n\n"
    << "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" << (dir / "wav").string()
    << "\" }\ninputs = { audio = { from = \"tts/audio\", queue = 256, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" << (dir / "rec.jsonl").string()
    << "\" }\ninputs = { in = [{ from = \"tree/say\", queue = 64 }, { from = \"tts/audio\", queue = 1024, policy = "
       "\"block\" }] }\n\n"
    << "[tree]\nroot = \"lines\"\n\n[tree.nodes.lines]\ntype = \"Sequence\"\nchildren = [";
  for (int r = 0; r < repeats; ++r) {
    for (const auto& line : kLines) {
      p << "\n  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = \"" << line
        << "\" } },\n  { type = \"WaitMessage\", topic = \"speaker/spoken\", since = \"start\", timeout_ms = 60000 },";
    }
  }
  p << "\n]\n";
  return p.str();
}

}  // namespace

nlohmann::json run_tts(const Settings& settings) {
  const int repeats = settings.quick ? 1 : 3;
  nlohmann::json out = nlohmann::json::array();
  std::printf("\n== actuator.tts_flite: first audio and real-time factor (%zu lines x %d) ==\n", kLines.size(),
              repeats);
  std::printf("  %-6s %28s %28s\n", "voice", "first audio ms p50 / p90", "rtf (wall) p50 / p90");
  for (const std::string voice : {"slt", "rms", "awb", "kal"}) {
    ScratchDir dir;
    auto runtime = make_runtime(dir.write("tts.toml", tts_pipeline(dir.path(), voice, repeats)));
    runtime->start();
    if (runtime->wait() != vita::core::RunOutcome::tree_success) throw std::runtime_error("tts pipeline failed");

    // Publication time of each line, then per utterance id: first chunk, last chunk, frames.
    std::vector<std::int64_t> said;
    struct Line {
      std::int64_t first = 0, last = 0;
      long long frames = 0;
      int rate = 0;
    };
    std::map<int, Line> lines;
    std::ifstream in(dir.path() / "rec.jsonl");
    for (std::string text; std::getline(in, text);) {
      const auto r = nlohmann::json::parse(text);
      const auto t = r["t_steady_ns"].get<std::int64_t>();
      if (r["type"] == "utterance") said.push_back(t);
      if (r["type"] != "audio") continue;
      const int index = std::stoi(r["body"]["utterance"].get<std::string>().substr(4)) - 1;  // "tts-N"
      auto& l = lines[index];
      if (l.first == 0) l.first = t;
      l.last = t;
      l.frames += r["body"]["frames"].get<long long>();
      l.rate = r["body"]["rate"].get<int>();
    }
    std::vector<double> first_ms, rtf;
    for (const auto& [index, l] : lines) {
      if (index < 0 || static_cast<std::size_t>(index) >= said.size() || l.frames == 0) continue;
      first_ms.push_back(static_cast<double>(l.first - said[static_cast<std::size_t>(index)]) / 1e6);
      const double audio_s = static_cast<double>(l.frames) / l.rate;
      rtf.push_back(static_cast<double>(l.last - said[static_cast<std::size_t>(index)]) / 1e9 / audio_s);
    }
    const auto f = summarize(first_ms), r = summarize(rtf);
    std::printf("  %-6s %17.1f / %8.1f %17.4f / %8.4f\n", voice.c_str(), f.p50, f.p90, r.p50, r.p90);
    // Stats' own to_json rounds to 0.1 (microsecond figures); these need their decimals.
    out.push_back({{"voice", voice},
                   {"lines", first_ms.size()},
                   {"first_audio_ms", {{"p50", f.p50}, {"p90", f.p90}, {"max", f.max}}},
                   {"rtf_wall", {{"p50", r.p50}, {"p90", r.p90}, {"max", r.max}}}});
  }
  return out;
}

}  // namespace vita_bench
