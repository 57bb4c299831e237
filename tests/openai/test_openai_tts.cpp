// actuator.tts_openai against a local HTTP server (Boost.Beast, FakeOpenAiServer) that speaks
// the /v1/audio/speech protocol: the request per sentence, audio decoded and published while
// the reply is still arriving (pcm, a streamed WAV, server-sent base64 deltas), streamed lines,
// every way the server can fail, and the plugin in a real pipeline writing the speaker's WAV.
#include <vita_test/fake_openai_server.hpp>
#include "../audio/audio_helpers.hpp"
#include "openai_test_helpers.hpp"

#include <vita_audio/encoded_audio.hpp>
#include <vita_audio/resampler.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_openai/api.hpp>

#include <atomic>
#include <cmath>

using audio_test::json;
using audio_test::TempDir;
using vita_test::EnvVar;
using vita_test::FakeOpenAiServer;
using vita_test::FakeReply;
using vita_test::PluginNode;
using vita_test::RecordingContext;

namespace {

const std::string kKey = "sk-tts-0123456789abcdef";

// A tone as 16-bit samples: distinct per request, so a test can tell whose audio it hears.
std::vector<std::int16_t> tone(int rate, double hz, double seconds) {
  std::vector<std::int16_t> s(static_cast<std::size_t>(std::lround(rate * seconds)));
  for (std::size_t i = 0; i < s.size(); ++i)
    s[i] = static_cast<std::int16_t>(std::lround(8000 * std::sin(2 * M_PI * hz * static_cast<double>(i) / rate)));
  return s;
}

std::string pcm_bytes(const std::vector<std::int16_t>& s) {
  std::string b;
  for (std::int16_t v : s) {
    b += static_cast<char>(static_cast<std::uint16_t>(v) & 0xff);
    b += static_cast<char>(static_cast<std::uint16_t>(v) >> 8);
  }
  return b;
}

// What the node published on `audio`: the chunks with their marks.
struct Heard {
  std::vector<float> samples;
  std::vector<vita::audio::StreamMark> marks;
  std::vector<int> rates;
  std::size_t chunks = 0;  // with samples
};
Heard heard(const RecordingContext& ctx) {
  Heard h;
  for (const auto& [port, m] : ctx.published) {
    if (port != "audio") continue;
    const auto chunk = vita::msg::AudioChunk::from_message(m);
    h.samples.insert(h.samples.end(), chunk.samples.begin(), chunk.samples.end());
    h.marks.push_back(vita::audio::read_mark(m));
    h.rates.push_back(chunk.rate);
    if (!chunk.samples.empty()) ++h.chunks;  // an empty chunk only carries an end mark
  }
  return h;
}

std::vector<json> requests_records(const RecordingContext& ctx) {
  std::vector<json> out;
  for (const auto& [port, m] : ctx.published)
    if (port == "requests") out.push_back(vita::msg::Record::from_message(m).fields);
  return out;
}

vita::Message line(const std::string& text, const std::string& line_id = "", std::optional<bool> final = {}) {
  vita::msg::Utterance u;
  u.text = text;
  if (!line_id.empty()) u.meta["line"] = line_id;
  if (final) u.meta["final"] = *final;
  return u.to_message();
}

void say(PluginNode& tts, RecordingContext& ctx, const vita::Message& m, const std::string& port = "utterance") {
  vita::Input in{port, m};
  tts.node->on_message(ctx, in);
}

json params(const FakeOpenAiServer& server, json more = json::object()) {
  json p = {{"base_url", server.base_url()}, {"api_key_env", "VITA_TEST_TTS_KEY"}, {"timeout_ms", 5000}};
  p.update(more);
  return p;
}

}  // namespace

TEST_CASE("actuator.tts_openai asks for each sentence and publishes its PCM in chunks, marked with the line",
          "[openai][tts]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_TTS_KEY", kKey);
  const auto first = tone(24000, 440, 0.5), second = tone(24000, 660, 0.3);
  server.enqueue("/v1/audio/speech", FakeOpenAiServer::speech(pcm_bytes(first), 1001));  // pieces end mid-sample
  server.enqueue("/v1/audio/speech", FakeOpenAiServer::speech(pcm_bytes(second), 4096));
  PluginNode tts("actuator.tts_openai", params(server, {{"voice", "nova"}, {"speed", 1.25}}));
  RecordingContext ctx;
  say(tts, ctx, line("That sounds lovely. What made it special?"));

  const auto reqs = server.requests();
  REQUIRE(reqs.size() == 2);
  CHECK(reqs[0].path() == "/v1/audio/speech");
  CHECK(reqs[0].header("authorization") == "Bearer " + kKey);
  const json body = reqs[0].json();
  CHECK(body == json{{"model", "tts-1"},
                     {"input", "That sounds lovely."},
                     {"voice", "nova"},
                     {"response_format", "pcm"},
                     {"speed", 1.25}});
  CHECK(reqs[1].json()["input"] == "What made it special?");

  const Heard h = heard(ctx);
  REQUIRE(h.samples.size() == first.size() + second.size());
  for (std::size_t i = 0; i < first.size(); ++i) REQUIRE(h.samples[i] == Approx(first[i] / 32768.0).margin(1e-7));
  for (std::size_t i = 0; i < second.size(); ++i)
    REQUIRE(h.samples[first.size() + i] == Approx(second[i] / 32768.0).margin(1e-7));
  // 50 ms chunks at the server's 24 kHz: 10 for the first sentence, 6 for the second (and the
  // line's end mark on an empty chunk, since the audio ended on a chunk boundary).
  CHECK(h.chunks == 16);
  for (int r : h.rates) CHECK(r == 24000);
  for (std::size_t i = 0; i < h.marks.size(); ++i) {
    CHECK(h.marks[i].utterance == "tts-1");
    CHECK(h.marks[i].end == (i + 1 == h.marks.size()));
  }
  const auto records = requests_records(ctx);
  REQUIRE(records.size() == 2);
  CHECK(records[0]["sentence"] == 0);
  CHECK(records[1]["sentence"] == 1);
  CHECK(records[0]["seconds"].get<double>() == Approx(0.5));
  CHECK(records[1]["first_audio_s"].is_number());
  CHECK_FALSE(records[0].contains("error"));
  CHECK(ctx.logs().find(kKey) == std::string::npos);
}

TEST_CASE("actuator.tts_openai publishes the first audio while the server is still sending the sentence",
          "[openai][tts]") {
  FakeOpenAiServer server;
  auto reply = FakeOpenAiServer::speech(pcm_bytes(tone(24000, 300, 1.0)), 4800);  // 10 pieces of 100 ms
  reply.hold_at = 2;  // the rest waits until the test has seen audio
  server.enqueue("/v1/audio/speech", reply);
  PluginNode tts("actuator.tts_openai", params(server, {{"api_key_env", ""}, {"auth", "none"}, {"timeout_ms", 3000}}));
  RecordingContext ctx;
  bool audio_while_held = false;
  ctx.on_publish = [&](const std::string& port, const vita::Message&) {
    if (port == "audio" && !audio_while_held) {
      audio_while_held = true;
      server.release();
    }
  };
  say(tts, ctx, line("One long sentence."));
  // Without streaming, nothing would reach `audio` before the whole body (never, while held):
  // the request would time out instead.
  CHECK(audio_while_held);
  const auto records = requests_records(ctx);
  REQUIRE(records.size() == 1);
  CHECK_FALSE(records[0].contains("error"));
  CHECK(heard(ctx).samples.size() == 24000);
}

TEST_CASE("actuator.tts_openai reads a streamed WAV of unknown length and resamples it to the pipeline's rate",
          "[openai][tts]") {
  FakeOpenAiServer server;
  const auto samples = tone(22050, 500, 0.8);
  std::string wav = vita::audio::wav_bytes(samples, 22050);
  // As a streaming server writes it: it cannot know the sizes when the header goes out.
  for (std::size_t at : {std::size_t{4}, std::size_t{40}}) {
    wav[at] = wav[at + 1] = wav[at + 2] = wav[at + 3] = static_cast<char>(0xff);
  }
  server.enqueue("/v1/audio/speech", FakeOpenAiServer::speech(wav, 7));  // the header arrives in bits
  PluginNode tts("actuator.tts_openai",
                 params(server, {{"api_key_env", ""}, {"auth", "none"}, {"response_format", "wav"}, {"rate", 16000}}));
  RecordingContext ctx;
  say(tts, ctx, line("Hello."));
  CHECK(server.requests().at(0).json()["response_format"] == "wav");
  const Heard h = heard(ctx);
  for (int r : h.rates) CHECK(r == 16000);
  CHECK(static_cast<double>(h.samples.size()) / 16000 == Approx(0.8).margin(0.001));
  // The tone survives the resampling: its energy stays at 500 Hz (Goertzel at 500 vs 1500 Hz).
  auto power = [&](double hz) {
    double re = 0, im = 0;
    for (std::size_t i = 0; i < h.samples.size(); ++i) {
      re += h.samples[i] * std::cos(2 * M_PI * hz * static_cast<double>(i) / 16000);
      im += h.samples[i] * std::sin(2 * M_PI * hz * static_cast<double>(i) / 16000);
    }
    return re * re + im * im;
  };
  CHECK(power(500) > 1000 * power(1500));
  CHECK(h.marks.back().end);
  CHECK_FALSE(requests_records(ctx).at(0).contains("error"));
}

TEST_CASE(
    "actuator.tts_openai takes base64 deltas of stream_format sse and sends instructions to models that take them",
    "[openai][tts]") {
  FakeOpenAiServer server;
  const auto samples = tone(24000, 350, 0.4);
  server.enqueue("/v1/audio/speech", FakeOpenAiServer::speech_sse(pcm_bytes(samples), 999));
  PluginNode tts("actuator.tts_openai", params(server, {{"api_key_env", ""},
                                                        {"auth", "none"},
                                                        {"model", "gpt-4o-mini-tts"},
                                                        {"voice", "coral"},
                                                        {"stream_format", "sse"},
                                                        {"instructions", "Speak warmly and calmly."}}));
  RecordingContext ctx;
  say(tts, ctx, line("Take your time."));
  const json body = server.requests().at(0).json();
  CHECK(body["stream_format"] == "sse");
  CHECK(body["instructions"] == "Speak warmly and calmly.");
  const Heard h = heard(ctx);
  REQUIRE(h.samples.size() == samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) REQUIRE(h.samples[i] == Approx(samples[i] / 32768.0).margin(1e-7));
  CHECK_FALSE(requests_records(ctx).at(0).contains("error"));
}

TEST_CASE("actuator.tts_openai makes the pieces of a streamed line one utterance", "[openai][tts]") {
  FakeOpenAiServer server;
  for (int i = 0; i < 4; ++i)
    server.enqueue("/v1/audio/speech", FakeOpenAiServer::speech(pcm_bytes(tone(24000, 300 + 100 * i, 0.2)), 2048));
  PluginNode tts("actuator.tts_openai", params(server, {{"api_key_env", ""}, {"auth", "none"}}));
  RecordingContext ctx;
  say(tts, ctx, line("First sentence.", "reply-7", false));
  say(tts, ctx, line("Second one. Third one.", "reply-7", true));
  say(tts, ctx, line("A line of its own."));
  const Heard h = heard(ctx);
  std::vector<std::string> ids;
  int ends = 0;
  for (const auto& m : h.marks) {
    if (ids.empty() || ids.back() != m.utterance) ids.push_back(m.utterance);
    ends += m.end ? 1 : 0;
  }
  CHECK(ids == std::vector<std::string>{"reply-7", "tts-1"});
  CHECK(ends == 2);
  const auto records = requests_records(ctx);
  REQUIRE(records.size() == 4);
  CHECK(records[2]["utterance"] == "reply-7");
  CHECK(records[2]["sentence"] == 2);  // numbered across the pieces
  CHECK(records[3]["sentence"] == 0);
}

TEST_CASE("actuator.tts_openai reports a failed request and still ends the line", "[openai][tts]") {
  FakeOpenAiServer server;
  server.require_key(kKey);
  EnvVar key("VITA_TEST_TTS_KEY", kKey);

  struct Case {
    std::string name;
    FakeReply reply;
    std::string expected;  // in the error
    bool some_audio;
  };
  FakeReply slow = FakeOpenAiServer::speech(pcm_bytes(tone(24000, 200, 0.2)), 4096);
  slow.delay = std::chrono::milliseconds(1500);
  FakeReply cut = FakeOpenAiServer::speech(pcm_bytes(tone(24000, 200, 0.5)), 4800);
  cut.pieces.resize(3);
  cut.cut = true;
  std::vector<Case> cases = {
      {"server error", FakeOpenAiServer::error(500, "server_error", "The server had an error"), "HTTP 500", false},
      {"bad voice", FakeOpenAiServer::error(400, "invalid_request_error", "Invalid voice 'bob'"), "Invalid voice",
       false},
      {"deadline", slow, "timeout", false},
      {"cut short", cut, "network error", true},
      {"JSON instead of audio", FakeOpenAiServer::raw(200, "application/json", {R"({"status":"queued"})"}),
       "JSON, not audio", true},
      {"odd byte count", FakeOpenAiServer::raw(200, "application/octet-stream", {std::string(101, '\x01')}),
       "inside a sample", true},
  };
  for (auto& c : cases) {
    DYNAMIC_SECTION(c.name) {
      server.enqueue("/v1/audio/speech", c.reply);
      PluginNode tts("actuator.tts_openai", params(server, {{"timeout_ms", 800}}));
      RecordingContext ctx;
      say(tts, ctx, line("Hello there."));
      const auto records = requests_records(ctx);
      REQUIRE(records.size() == 1);
      REQUIRE(records[0].contains("error"));
      INFO(records[0]["error"]);
      CHECK(records[0]["error"].get<std::string>().find(c.expected) != std::string::npos);
      const Heard h = heard(ctx);
      REQUIRE_FALSE(h.marks.empty());
      CHECK(h.marks.back().end);  // the speaker and the session are not left waiting
      CHECK(h.marks.back().utterance == "tts-1");
      CHECK((h.samples.size() > 0) == c.some_audio);
      CHECK(ctx.logs().find("speech request failed") != std::string::npos);
      CHECK(ctx.logs().find(kKey) == std::string::npos);
    }
  }
}

TEST_CASE("actuator.tts_openai refuses settings the API would refuse, naming the parameter", "[openai][tts]") {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  auto library = registry.load("actuator.tts_openai");
  auto configure = [&](json p) {
    json all = json::object();
    for (const auto& spec : library->contract().params)
      if (!spec.default_value.is_null()) all[spec.name] = spec.default_value;
    all.update(p);
    library->create_node()->configure(vita::Params(all));
  };
  EnvVar key("VITA_TEST_TTS_KEY", kKey);
  const json base = {{"api_key_env", "VITA_TEST_TTS_KEY"}};
  auto key_of = [&](json p) -> std::string {
    json all = base;
    all.update(p);
    try {
      configure(all);
    } catch (const vita::ConfigError& e) {
      return e.key();
    }
    return "";
  };
  CHECK(key_of({{"instructions", "Cheerfully."}}) == "instructions");
  CHECK(key_of({{"model", "tts-1-hd"}, {"stream_format", "sse"}}) == "stream_format");
  CHECK(key_of({{"voice", ""}}) == "voice");
  CHECK(key_of({{"api_key_env", "VITA_TEST_TTS_NO_SUCH_KEY"}}) == "api_key_env");
  CHECK(key_of({{"model", "gpt-4o-mini-tts"}, {"instructions", "Cheerfully."}, {"stream_format", "sse"}}).empty());
}

TEST_CASE("actuator.tts_openai in a pipeline: the speaker's WAV file is the speech the server sent",
          "[openai][tts][flite]") {
  TempDir dir;
  FakeOpenAiServer server;
  // The server speaks for real: flite's rms voice, at OpenAI's 24 kHz.
  std::vector<std::int16_t> sent;
  server.on("/v1/audio/speech", [&](const vita_test::RecordedRequest& r) {
    const auto voice = audio_test::flite_say(dir / "server.wav", r.json().at("input").get<std::string>(), "rms");
    vita::audio::Resampler to24k(voice.rate, 24000, 1);
    std::vector<float> up;
    to24k.process(voice.samples.data(), voice.samples.size(), up);
    to24k.flush(up);
    std::vector<std::int16_t> pcm;
    for (float v : up) pcm.push_back(static_cast<std::int16_t>(std::lround(std::clamp(v, -1.0f, 1.0f) * 32767)));
    sent.insert(sent.end(), pcm.begin(), pcm.end());
    return FakeOpenAiServer::speech(pcm_bytes(pcm), 4800);
  });
  const auto wavs = dir / "spoken";
  const std::string p =
      audio_test::pipeline_header("tts-openai") +
      "[[node]]\nid = \"script\"\nplugin = \"sensor.text_script\"\nparams = { lines = [\"Thank you for "
      "sharing that. What would you like to try this week?\"], interval_ms = 50 }\n\n"
      "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_openai\"\nparams = { base_url = \"" +
      server.base_url() +
      "\", api_key_env = \"\", auth = \"none\", voice = \"echo\" }\n"
      "inputs = { text = \"script/text\" }\n\n"
      "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
      wavs.string() +
      "\" }\ninputs = { audio = { from = \"voice/audio\", queue = 4096, policy = \"block\" } }\n\n"
      "[tree]\nroot = \"said\"\n\n[tree.nodes.said]\ntype = \"WaitMessage\"\ntopic = \"speaker/spoken\"\n"
      "timeout_ms = 60000\n";
  const auto r = audio_test::vita_run(dir.write("p.toml", p));
  INFO(r.out);
  REQUIRE(r.status == 0);
  REQUIRE(server.requests().size() == 2);  // two sentences, two requests
  const auto played = vita::audio::read_sound_file(wavs / "utterance-0001.wav");
  CHECK(played.rate == 24000);
  REQUIRE(played.samples.size() == sent.size());
  double max_diff = 0;
  for (std::size_t i = 0; i < sent.size(); ++i)
    max_diff = std::max(max_diff, std::abs(played.samples[i] - sent[i] / 32768.0));
  CHECK(max_diff < 1.0 / 16384);  // the speaker's 16-bit file holds the same samples
  const auto loud = audio_test::loud_span(played.samples, played.rate);
  CHECK(loud.end_s - loud.start_s > 2.0);  // two sentences of real speech
}

TEST_CASE("the audio decoder and base64 say what is wrong with what a server sent", "[openai][tts][unit]") {
  using vita::audio::EncodedAudioDecoder;
  std::vector<float> out;
  EncodedAudioDecoder not_wav(EncodedAudioDecoder::Format::wav);
  CHECK_THROWS_WITH(not_wav.feed("ID3\x04 an mp3 file....", out), Catch::Contains("not a WAV file"));

  auto wav24 = vita::audio::wav_bytes(tone(16000, 100, 0.01), 16000);
  wav24[34] = 24;  // bits per sample
  EncodedAudioDecoder deep(EncodedAudioDecoder::Format::wav);
  CHECK_THROWS_WITH(deep.feed(wav24, out), Catch::Contains("24 bits"));

  // A known length that is not reached, and a WAV's trailing chunk that is not audio.
  const auto samples = tone(16000, 100, 0.01);
  const auto wav = vita::audio::wav_bytes(samples, 16000);
  EncodedAudioDecoder shorted(EncodedAudioDecoder::Format::wav);
  shorted.feed(wav.substr(0, wav.size() - 10), out);
  CHECK(shorted.unfinished().find("10 bytes short") != std::string::npos);
  EncodedAudioDecoder trailing(EncodedAudioDecoder::Format::wav);
  out.clear();
  trailing.feed(wav + std::string("LIST\x04\0\0\0abcd", 12), out);
  CHECK(out.size() == samples.size());
  CHECK(trailing.unfinished().empty());

  CHECK(vita::openai::base64_decode(FakeOpenAiServer::base64("any carnal pleas")) == "any carnal pleas");
  CHECK(vita::openai::base64_decode("aGk=") == "hi");
  CHECK(vita::openai::base64_decode("aGk") == "hi");
  CHECK_THROWS_WITH(vita::openai::base64_decode("aG*k"), Catch::Contains("offset 2"));
  CHECK_THROWS_WITH(vita::openai::base64_decode("aGk=aGk="), Catch::Contains("after '='"));
  CHECK_THROWS_WITH(vita::openai::base64_decode("aGkab"), Catch::Contains("ends inside a byte"));
}
