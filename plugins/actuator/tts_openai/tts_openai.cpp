// actuator.tts_openai: the robot's lines spoken by any OpenAI-compatible POST /v1/audio/speech
// (OpenAI; local servers such as openedai-speech, Kokoro-FastAPI or LocalAI). It takes the same
// inputs as actuator.tts_flite and marks its audio the same way, so a pipeline swaps one for
// the other by editing the node's plugin and params.
//
// Each sentence is its own request, and its audio goes out chunk by chunk while the reply is
// still arriving (raw PCM, or a WAV whose header announces no length, or server-sent base64
// deltas), so the first words play before the server has finished the sentence, let alone the
// line. Failures (deadline, HTTP status, network, audio that does not decode) are handled like
// the other OpenAI plugins: one redacted line in the log and in the `requests` record, and the
// line still ends (its end mark is published), so the speaker and the session go on.
#include <vita/vita.hpp>

#include <vita_audio/encoded_audio.hpp>
#include <vita_audio/speech_out.hpp>
#include <vita_openai/api.hpp>
#include <vita_openai/endpoint_params.hpp>
#include <vita_openai/sentences.hpp>
#include <vita_openai/sse.hpp>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace {

namespace oa = vita::openai;
using Clock = std::chrono::steady_clock;

class OpenAiTts final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.tts_openai", vita::Kind::actuator,
                     "Speech synthesis by an OpenAI-compatible /audio/speech server, streamed out as it arrives");
    c.version = "0.1.0";
    c.optional_input("utterance", "utterance", "The robot's lines to say (tree/say)");
    c.optional_input("text", "text", "Plain text to say (final transcripts only)");
    c.output("audio", "audio", "The speech, marked with the utterance id; its last chunk carries end: true");
    c.output("requests", "record",
             "Per sentence: {utterance, sentence, text, request_s, first_audio_s, seconds, rate, error}");
    vita::openai::declare_endpoint_params(c, "http://127.0.0.1:8000/v1");
    c.param("model", vita::ParamType::string, "Speech model: tts-1, tts-1-hd, gpt-4o-mini-tts, or a local server's")
        .def("tts-1");
    c.param("voice", vita::ParamType::string,
            "Voice name (OpenAI: alloy, ash, coral, echo, fable, nova, onyx, sage, shimmer, ...)")
        .def("alloy");
    c.param("instructions", vita::ParamType::string,
            "How to speak (tone, pace), for models that take it (not tts-1 / tts-1-hd); \"\" for none")
        .def("");
    c.param("response_format", vita::ParamType::string, "pcm (headerless 16-bit samples at pcm_rate) or wav")
        .def("pcm")
        .one_of({"pcm", "wav"});
    c.param("pcm_rate", vita::ParamType::integer, "Rate of pcm replies (OpenAI: 24000; some local servers differ)")
        .def(24000)
        .range(8000, 96000);
    c.param("stream_format", vita::ParamType::string,
            "audio (the bytes as they come) or sse (base64 deltas; not for tts-1 / tts-1-hd)")
        .def("audio")
        .one_of({"audio", "sse"});
    c.param("speed", vita::ParamType::number, "Speaking rate relative to the voice's own").def(1.0).range(0.25, 4.0);
    c.param("timeout_ms", vita::ParamType::integer, "Deadline for one sentence's request, its whole audio included")
        .def(30000)
        .range(50, 600000);
    c.param("rate", vita::ParamType::integer, "Output rate (0: the server's own)").def(0).range(0, 96000);
    c.param("chunk_ms", vita::ParamType::integer, "Duration of each audio chunk").def(50).range(5, 1000);
    c.param("by_sentence", vita::ParamType::boolean,
            "One request per sentence, so speech starts after the first (false: the whole line at once)")
        .def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    endpoint_ = oa::endpoint_from(p);
    speech_.model = p.get<std::string>("model");
    if (speech_.model.empty()) throw vita::ConfigError("model", "model must not be empty");
    speech_.voice = p.get<std::string>("voice");
    if (speech_.voice.empty()) throw vita::ConfigError("voice", "voice must not be empty");
    speech_.instructions = p.get<std::string>("instructions");
    speech_.response_format = p.get<std::string>("response_format");
    speech_.stream_format = p.get<std::string>("stream_format");
    speech_.speed = p.get<double>("speed");
    // The API refuses these for its first two models; saying so here beats an HTTP 400 per line.
    const bool tts1 = speech_.model == "tts-1" || speech_.model == "tts-1-hd";
    if (tts1 && !speech_.instructions.empty())
      throw vita::ConfigError("instructions",
                              "model '" + speech_.model + "' takes no instructions (gpt-4o-mini-tts does)");
    if (tts1 && speech_.stream_format == "sse")
      throw vita::ConfigError("stream_format",
                              "model '" + speech_.model + "' cannot stream sse; use stream_format = \"audio\"");
    pcm_rate_ = p.get<int>("pcm_rate");
    timeout_ = std::chrono::milliseconds(p.get<long long>("timeout_ms"));
    by_sentence_ = p.get<bool>("by_sentence");
    out_.emplace(p.get<int>("rate"), p.get<int>("chunk_ms"));
    http_ = std::make_unique<vita::http::Client>(oa::http_options());
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (auto piece = vita::audio::line_to_say(in)) speak(ctx, *piece);
  }

 private:
  void speak(vita::Context& ctx, const vita::audio::LineToSay& piece) {
    const std::string& text = piece.text;
    const bool final = piece.final;
    auto& line = lines_.add(piece);
    const auto parts = by_sentence_ ? oa::split_sentences(text) : std::vector<std::string>{text};
    std::vector<std::string> said;
    for (const auto& s : parts)
      if (s.find_first_not_of(" \t\n") != std::string::npos) said.push_back(s);
    for (std::size_t i = 0; i < said.size(); ++i) {
      line.offset_s += say(ctx, line.utterance, line.sentences++, said[i], final && i + 1 == said.size(), line.said());
    }
    if (said.empty() && final)
      out_->end_without_audio(vita::audio::ChunkedAudioOut::to_port(ctx, line.utterance, line.said()), pcm_rate_);
  }

  // One sentence: the request, its audio published as it arrives; returns its duration.
  // `line_said` is the line so far, which its end mark carries.
  double say(vita::Context& ctx, const std::string& utterance, int index, const std::string& text, bool last,
             const nlohmann::json& line_said) {
    vita::http::Request request;
    request.url = endpoint_->url("/audio/speech");
    request.headers = endpoint_->headers();
    request.body = oa::speech_request(speech_, text).dump();
    request.timeout = timeout_;

    const auto format = speech_.response_format == "wav" ? vita::audio::EncodedAudioDecoder::Format::wav
                                                         : vita::audio::EncodedAudioDecoder::Format::pcm16;
    vita::audio::EncodedAudioDecoder decoder(format, pcm_rate_, 1);
    const auto publish = vita::audio::ChunkedAudioOut::to_port(ctx, utterance, line_said);
    std::vector<float> samples;
    std::string decode_error;
    std::optional<double> first_audio_s;
    const auto t0 = Clock::now();

    // Audio bytes, from the body itself or from the stream's deltas.
    auto take_audio = [&](std::string_view bytes) {
      samples.clear();
      decoder.feed(bytes, samples);
      if (samples.empty()) return;
      if (!out_->begun()) {
        out_->begin(decoder.rate(), decoder.channels());
        first_audio_s = std::chrono::duration<double>(Clock::now() - t0).count();
      }
      out_->add(samples.data(), samples.size(), publish);
    };
    oa::SseParser sse;
    oa::SpeechStream stream;
    const bool use_sse = speech_.stream_format == "sse";
    const vita::http::DataHandler on_data = [&](std::string_view bytes) {
      try {
        if (use_sse) {
          sse.feed(bytes, [&](const std::string& data) { stream.event(data, take_audio); });
        } else {
          take_audio(bytes);
        }
        return true;
      } catch (const std::exception& e) {
        decode_error = endpoint_->redact(e.what());
        return false;  // stop the transfer: the rest would not decode either
      }
    };
    const vita::http::Response response = http_->send(request, on_data);
    const double request_s = std::chrono::duration<double>(Clock::now() - t0).count();

    std::string error = !decode_error.empty() ? decode_error : oa::describe_failure(response, *endpoint_);
    if (error.empty() && response.content_type.rfind("application/json", 0) == 0)
      error = "the server answered JSON, not audio: " + endpoint_->redact(response.body.substr(0, 200));
    if (error.empty() && use_sse && !stream.done()) error = "the speech stream ended without speech.audio.done";
    if (error.empty()) error = decoder.unfinished();
    if (!error.empty()) ctx.log().warn("{} sentence {}: speech request failed: {}", utterance, index, error);

    double seconds = 0;
    if (out_->begun()) {
      seconds = out_->finish(last, publish);
    } else if (last) {
      out_->end_without_audio(publish, pcm_rate_);
    }
    if (error.empty())
      ctx.log().info("{} sentence {}: {:.2f} s, first audio after {:.0f} ms: {}", utterance, index, seconds,
                     first_audio_s.value_or(request_s) * 1000, text);

    vita::msg::Record r;
    r.fields = {{"utterance", utterance},
                {"sentence", index},
                {"text", text},
                {"request_s", request_s},
                {"first_audio_s", first_audio_s ? nlohmann::json(*first_audio_s) : nlohmann::json(nullptr)},
                {"seconds", seconds},
                {"rate", out_->rate()}};
    if (!error.empty()) r.fields["error"] = error;
    ctx.publish("requests", r.to_message());
    return seconds;
  }

  std::unique_ptr<oa::Endpoint> endpoint_;
  std::unique_ptr<vita::http::Client> http_;
  oa::SpeechSettings speech_;
  int pcm_rate_ = 24000;
  std::chrono::milliseconds timeout_{30000};
  bool by_sentence_ = true;
  vita::audio::LineJoiner lines_{"tts-"};
  std::optional<vita::audio::ChunkedAudioOut> out_;
};

}  // namespace

VITA_PLUGIN(OpenAiTts)
