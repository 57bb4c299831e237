// detector.stt_openai in a real pipeline (sensor.audio_file -> detector.vad -> the recogniser)
// against a local HTTP server (Boost.Beast, FakeOpenAiServer) that speaks the
// /v1/audio/transcriptions protocol: what is sent (multipart form, a WAV of the segment, the
// key from the environment), what is published, and every way the server can fail.
#include <vita_test/fake_openai_server.hpp>
#include "../audio/audio_helpers.hpp"
#include "openai_test_helpers.hpp"

#include <map>

using audio_test::json;
using audio_test::TempDir;
using vita_test::EnvVar;
using vita_test::FakeOpenAiServer;
using vita_test::FakeReply;
using vita_test::RecordedRequest;
namespace fs = std::filesystem;

namespace {

const std::string kKey = "sk-stt-0123456789abcdef";

// The parts of a multipart/form-data body by name: {headers of the part, value}.
struct Part {
  std::string headers, value;
};
std::map<std::string, Part> form_parts(const RecordedRequest& r) {
  const std::string type = r.header("content-type");
  const std::string marker = "boundary=";
  REQUIRE(type.rfind("multipart/form-data", 0) == 0);
  REQUIRE(type.find(marker) != std::string::npos);
  const std::string boundary = "--" + type.substr(type.find(marker) + marker.size());
  std::map<std::string, Part> parts;
  std::size_t pos = r.body.find(boundary);
  REQUIRE(pos == 0);
  while (true) {
    pos += boundary.size();
    if (r.body.compare(pos, 2, "--") == 0) break;  // the closing delimiter
    pos += 2;                                      // CRLF
    const std::size_t head_end = r.body.find("\r\n\r\n", pos);
    REQUIRE(head_end != std::string::npos);
    const std::string headers = r.body.substr(pos, head_end - pos);
    const std::size_t next = r.body.find("\r\n" + boundary, head_end + 4);
    REQUIRE(next != std::string::npos);
    const auto name_at = headers.find("name=\"") + 6;
    parts[headers.substr(name_at, headers.find('"', name_at) - name_at)] = {
        headers, r.body.substr(head_end + 4, next - head_end - 4)};
    pos = next + 2;
  }
  return parts;
}

std::uint32_t le32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<std::size_t>(i)]);
  return v;
}

FakeReply verbose(const std::string& text, double avg_logprob) {
  const json body = {
      {"task", "transcribe"},
      {"language", "english"},
      {"duration", 2.0},
      {"text", " " + text},
      {"segments",
       {{{"id", 0},
         {"start", 0.0},
         {"end", 2.0},
         {"text", " " + text},
         {"avg_logprob", avg_logprob},
         {"no_speech_prob", 0.01}}}},
      {"words",
       {{{"word", "first"}, {"start", 0.3}, {"end", 0.6}}, {{"word", "words"}, {"start", 0.6}, {"end", 1.0}}}}};
  return FakeOpenAiServer::raw(200, "application/json", {body.dump()});
}

struct Spoken {
  fs::path file;
  std::vector<double> speech_s;
};

Spoken answers(const TempDir& dir, const std::vector<std::string>& lines) {
  Spoken s;
  std::vector<float> x;
  int rate = 16000;
  for (const auto& line : lines) {
    const auto voice = audio_test::flite_say(dir / "line.wav", line, "rms");
    rate = voice.rate;
    const auto span = audio_test::loud_span(voice.samples, voice.rate);
    audio_test::append(x, audio_test::silence(rate, 1.5));
    audio_test::append(x, std::vector<float>(voice.samples.begin() + static_cast<std::ptrdiff_t>(span.start_s * rate),
                                             voice.samples.begin() + static_cast<std::ptrdiff_t>(span.end_s * rate)));
    s.speech_s.push_back(span.end_s - span.start_s);
  }
  audio_test::append(x, audio_test::silence(rate, 1.5));
  audio_test::mix(x, audio_test::noise(rate, static_cast<double>(x.size()) / rate, -60.0, 9));
  s.file = audio_test::write_wav(dir / "answers.wav", rate, x);
  return s;
}

std::vector<json> run(const TempDir& dir, const FakeOpenAiServer& server, const fs::path& wav,
                      const std::string& params) {
  const auto out = dir / "out.jsonl";
  fs::remove(out);
  const std::string p =
      audio_test::recogniser_pipeline(wav, out,
                                      "plugin = \"detector.stt_openai\"\nparams = { base_url = \"" + server.base_url() +
                                          "\", api_key_env = \"VITA_TEST_STT_KEY\"" + params + " }",
                                      "wait_for_transcript_ms = 30000", true);
  const auto r = audio_test::vita_run(dir.write("p.toml", p));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find(kKey) == std::string::npos);  // never in the logs
  // Every turn got its final; none ended because the VAD's wait for it ran out.
  CHECK(r.out.find("no final transcript") == std::string::npos);
  return audio_test::read_records(out);
}

std::vector<json> of_type(const std::vector<json>& records, const std::string& type) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["type"] == type) out.push_back(r);
  return out;
}

}  // namespace

TEST_CASE("detector.stt_openai sends each VAD segment as a WAV in a multipart form and publishes the transcript",
          "[openai][stt][flite]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_STT_KEY", kKey);
  server.enqueue("/v1/audio/transcriptions", verbose("I went for a walk.", -0.25));
  server.enqueue("/v1/audio/transcriptions", verbose("It was sunny.", -0.5));
  TempDir dir;
  const auto spoken = answers(dir, {"I went for a long walk by the river.", "It was sunny and warm."});
  const auto records = run(dir, server, spoken.file, "");

  const auto requests = server.requests();
  REQUIRE(requests.size() == 2);
  for (std::size_t i = 0; i < requests.size(); ++i) {
    INFO("request " << i);
    const auto& r = requests[i];
    CHECK(r.method == "POST");
    CHECK(r.path() == "/v1/audio/transcriptions");
    CHECK(r.header("authorization") == "Bearer " + kKey);
    const auto parts = form_parts(r);
    CHECK(parts.at("model").value == "whisper-1");
    CHECK(parts.at("response_format").value == "verbose_json");
    CHECK(parts.at("language").value == "en");
    CHECK(parts.at("timestamp_granularities[]").value == "word");
    const auto& file = parts.at("file");
    CHECK(file.headers.find("filename=\"speech.wav\"") != std::string::npos);
    CHECK(file.headers.find("Content-Type: audio/wav") != std::string::npos);
    // A 16 kHz mono 16-bit WAV of the segment with its pre- and post-roll.
    const std::string& wav = file.value;
    REQUIRE(wav.size() > 44);
    CHECK(wav.substr(0, 4) == "RIFF");
    CHECK(wav.substr(8, 8) == "WAVEfmt ");
    CHECK(le32(wav, 24) == 16000);
    CHECK(le32(wav, 40) == wav.size() - 44);
    const double seconds = static_cast<double>(wav.size() - 44) / 2.0 / 16000.0;
    CHECK(seconds == Approx(spoken.speech_s[i] + 0.2 + 0.15).margin(0.15));
  }

  const auto turns = audio_test::with_label(records, "end_of_turn");
  REQUIRE(turns.size() == 2);
  CHECK(turns[0]["body"]["data"]["text"] == "I went for a walk.");
  CHECK(turns[1]["body"]["data"]["text"] == "It was sunny.");
  const auto texts = of_type(records, "text");
  REQUIRE(texts.size() == 2);
  CHECK(texts[0]["body"]["final"] == true);
  CHECK(texts[0]["body"]["confidence"].get<double>() == Approx(std::exp(-0.25)));
  CHECK(texts[1]["body"]["confidence"].get<double>() == Approx(std::exp(-0.5)));
  CHECK(static_cast<double>(texts[0]["body"]["start_ns"].get<std::int64_t>()) / 1e9 ==
        Approx(turns[0]["body"]["data"]["start_s"].get<double>()).margin(1e-6));
  const auto details = of_type(records, "record");
  REQUIRE(details.size() == 2);
  const json& f = details[0]["body"]["fields"];
  CHECK_FALSE(f.contains("error"));
  REQUIRE(f["words"].size() == 2);
  // Word times from the server are relative to the file, which starts 0.2 s before the onset.
  CHECK(f["words"][0]["start_s"].get<double>() == Approx(f["start_s"].get<double>() - 0.2 + 0.3).margin(0.001));
}

TEST_CASE("detector.stt_openai survives server errors, timeouts and broken replies with an empty final per segment",
          "[openai][stt][flite]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_STT_KEY", kKey);
  server.enqueue("/v1/audio/transcriptions", FakeOpenAiServer::error(500, "server_error", "The server had an error"));
  FakeReply slow = verbose("too late", -0.1);
  slow.delay = std::chrono::milliseconds(3000);
  server.enqueue("/v1/audio/transcriptions", slow);
  server.enqueue("/v1/audio/transcriptions", FakeOpenAiServer::raw(200, "application/json", {"this is not json"}));
  server.enqueue("/v1/audio/transcriptions",
                 FakeOpenAiServer::raw(200, "application/json", {"{\"text\": \"plain json reply\"}"}));
  TempDir dir;
  const auto spoken = answers(dir, {"My colleague brought me coffee.", "We laughed a lot at lunch.",
                                    "I finished a painting.", "I am proud of it."});
  const auto records = run(dir, server, spoken.file, ", timeout_ms = 800, response_format = \"json\"");

  REQUIRE(server.requests().size() == 4);
  CHECK(form_parts(server.requests()[0]).at("response_format").value == "json");
  CHECK(form_parts(server.requests()[0]).count("timestamp_granularities[]") == 0);
  const auto turns = audio_test::with_label(records, "end_of_turn");
  REQUIRE(turns.size() == 4);  // the session goes on: every answer is a turn
  const auto details = of_type(records, "record");
  REQUIRE(details.size() == 4);
  const auto error = [&](std::size_t i) { return details[i]["body"]["fields"].value("error", std::string()); };
  CHECK(error(0).find("HTTP 500") != std::string::npos);
  CHECK(error(0).find("The server had an error") != std::string::npos);
  CHECK(error(1).find("timeout") != std::string::npos);
  CHECK(error(2).find("not JSON") != std::string::npos);
  CHECK(error(3).empty());
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(turns[i]["body"]["data"]["text"] == "");
    CHECK(details[i]["body"]["fields"]["text"] == "");
  }
  CHECK(turns[3]["body"]["data"]["text"] == "plain json reply");
  CHECK(details[3]["body"]["fields"]["confidence"].is_null());  // json replies carry none
  const auto texts = of_type(records, "text");
  REQUIRE(texts.size() == 4);
  CHECK(texts[0]["body"]["confidence"].get<double>() == 0.0);
  CHECK(texts[3]["body"]["confidence"].get<double>() == 1.0);
}

TEST_CASE("detector.stt_openai refuses a missing key variable at configure time, naming it", "[openai][stt]") {
  EnvVar unset("VITA_TEST_STT_MISSING_KEY", std::nullopt);
  TempDir dir;
  const std::string p =
      audio_test::pipeline_header("stt-openai-key") +
      "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" +
      audio_test::write_wav(dir / "s.wav", 16000, audio_test::silence(16000, 0.5)).string() +
      "\" }\n\n[[node]]\nid = \"vad\"\nplugin = \"detector.vad\"\ninputs = { audio = \"mic/audio\" }\n\n"
      "[[node]]\nid = \"stt\"\nplugin = \"detector.stt_openai\"\n"
      "params = { api_key_env = \"VITA_TEST_STT_MISSING_KEY\" }\n"
      "inputs = { audio = \"mic/audio\", vad = \"vad/events\" }\n";
  const auto r = audio_test::vita_run(dir.write("p.toml", p));
  CHECK(r.status != 0);
  CHECK(r.out.find("VITA_TEST_STT_MISSING_KEY") != std::string::npos);
}

TEST_CASE("vita transcribe --backend openai asks the server named by --url", "[openai][stt][cli][flite]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_STT_KEY", kKey);
  server.enqueue("/v1/audio/transcriptions", verbose("I went for a walk.", -0.25));
  TempDir dir;
  const auto spoken = answers(dir, {"I went for a long walk by the river."});
  const auto r =
      vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) + " transcribe " +
                              vita::test::shell_quote(spoken.file.string()) + " --backend openai --url " +
                              server.base_url() + " --model whisper-large --api-key-env VITA_TEST_STT_KEY --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  const json out = json::parse(r.out.substr(r.out.find('{')));
  CHECK(out["text"] == "I went for a walk.");
  CHECK(out["speech_s"].get<double>() == Approx(spoken.speech_s[0]).epsilon(0.10));
  REQUIRE(server.requests().size() == 1);
  CHECK(form_parts(server.requests()[0]).at("model").value == "whisper-large");
}

// The end of the stream flushes this recogniser too: speech that runs to the end of the file,
// or nearly, is sent with what audio there is, and its words end the turn at once.
TEST_CASE("detector.stt_openai sends the speech buffered when the stream ends and its words end the turn",
          "[openai][stt][end_of_stream][flite]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_STT_KEY", kKey);
  TempDir dir;
  std::size_t sent = 0;
  for (const std::string voice : {"rms", "slt", "awb", "kal"}) {
    const auto said = audio_test::flite_say(dir / "said.wav", "Last week I planted tomatoes in the garden.", voice);
    for (const double trailing_s : {0.0, 0.1, 0.3}) {
      INFO("voice " << voice << ", " << trailing_s << " s after the speech");
      const auto trimmed = audio_test::trim_after_speech(said.samples, said.rate, trailing_s);
      const double audio_s = static_cast<double>(trimmed.size()) / said.rate;
      const std::string reply = voice + " planted tomatoes " + std::to_string(static_cast<int>(trailing_s * 10));
      server.enqueue("/v1/audio/transcriptions", verbose(reply, -0.2));
      const auto records = run(dir, server, audio_test::write_wav(dir / "trimmed.wav", said.rate, trimmed), "");

      const auto requests = server.requests();
      REQUIRE(requests.size() == sent + 1);  // the one segment, sent once
      ++sent;
      const auto turns = audio_test::with_label(records, "end_of_turn");
      REQUIRE(turns.size() == 1);
      const json& turn = turns[0]["body"]["data"];
      CHECK(turn["text"] == reply);
      CHECK(turn["at_end_of_audio"] == true);
      const auto texts = of_type(records, "text");
      REQUIRE(texts.size() == 1);
      const auto details = of_type(records, "record");
      REQUIRE(details.size() == 1);
      const json& f = details[0]["body"]["fields"];
      // Sent from the pre-roll before the onset; up to the post-roll after the speech, or to the
      // end of the audio when that comes first, which is then the stream's end doing.
      const double from_s = std::max(0.0, turn["start_s"].get<double>() - 0.2);
      const double to_s = std::min(audio_s, turn["end_s"].get<double>() + 0.15);
      const std::string& wav = form_parts(requests.back()).at("file").value;
      CHECK(static_cast<double>(wav.size() - 44) / 2.0 / 16000.0 == Approx(to_s - from_s).margin(0.002));
      const bool past_end = turn["end_s"].get<double>() + 0.15 > audio_s + 0.002;
      if (past_end || turn["end_s"].get<double>() + 0.15 < audio_s - 0.002) CHECK(f["end_of_stream"] == past_end);
      if (trailing_s == 0.0) CHECK(f["end_of_stream"] == true);
      // A segment the stream's end completed: its final passes the end on, for a turn waiting.
      if (f["end_of_stream"] == true) CHECK(texts[0]["body"].value("end", false));
    }
  }
}
