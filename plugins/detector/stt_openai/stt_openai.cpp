// detector.stt_openai: speech recognition by any OpenAI-compatible POST /v1/audio/transcriptions
// (OpenAI, whisper.cpp's server, faster-whisper servers). Like detector.stt_pocketsphinx it
// transcribes exactly the segments detector.vad finds, in stream time (vita_audio's
// SpeechAudio and SegmentQueue): each finished segment goes to the server as one WAV file.
// The API is not streaming, so there are finals only.
//
// Failures (deadline, HTTP status, network, a reply that is not a transcription) are handled
// as language.openai handles them: one redacted line in the log and in the record, and the
// session goes on: the segment's final is published with empty text, so a VAD waiting for it
// ends the turn rather than waiting out its own deadline.
#include <vita/vita.hpp>

#include <vita_audio/encoded_audio.hpp>
#include <vita_audio/speech_segments.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_openai/api.hpp>
#include <vita_openai/endpoint_params.hpp>

#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace {

namespace oa = vita::openai;

class OpenAiStt final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.stt_openai", vita::Kind::detector,
                     "Speech recognition of the VAD's segments by an OpenAI-compatible /audio/transcriptions server");
    c.version = "0.1.0";
    vita::audio::declare_segment_contract(c, "sent");
    c.output("text", "text",
             "One final transcript per segment, start_ns/end_ns in stream time (\"\" when it failed); the last one of "
             "an ended stream carries end: true");
    c.output("transcripts", "record",
             "Per final: {text, confidence, start_s, end_s, audio_s, request_s, end_of_stream (the audio ended before "
             "the segment's end and post-roll), words [{word, start_s, end_s}], error}");
    vita::openai::declare_endpoint_params(c, "http://127.0.0.1:8080/v1");
    c.param("model", vita::ParamType::string, "Transcription model (whisper-1, a local server's model name)")
        .def("whisper-1");
    c.param("response_format", vita::ParamType::string,
            "json (text only) or verbose_json (confidence from the segments' log-probabilities, word times)")
        .def("verbose_json")
        .one_of({"json", "verbose_json"});
    c.param("language", vita::ParamType::string, "ISO-639-1 language of the speech; \"\" lets the server detect it")
        .def("en");
    c.param("prompt", vita::ParamType::string, "Text that guides the model's style or vocabulary; \"\" for none")
        .def("");
    c.param("timeout_ms", vita::ParamType::integer, "Deadline for one segment's request, connection included")
        .def(10000)
        .range(50, 600000);
    c.param("rate", vita::ParamType::integer, "Rate of the WAV sent (16000 is what Whisper works at)")
        .def(16000)
        .range(8000, 48000);
    return c;
  }

  void configure(const vita::Params& p) override {
    endpoint_ = oa::endpoint_from(p);
    model_ = p.get<std::string>("model");
    if (model_.empty()) throw vita::ConfigError("model", "model must not be empty");
    response_format_ = p.get<std::string>("response_format");
    language_ = p.get<std::string>("language");
    prompt_ = p.get<std::string>("prompt");
    timeout_ = std::chrono::milliseconds(p.get<long long>("timeout_ms"));
    const int rate = p.get<int>("rate");
    const auto segments = vita::audio::read_segment_settings(p);
    input_.audio = vita::audio::SpeechAudio(rate, segments.buffer_s);
    pre_roll_s_ = segments.pre_roll_s;
    post_roll_s_ = segments.post_roll_s;
    max_segment_s_ = segments.max_segment_s;
    http_ = std::make_unique<vita::http::Client>(oa::http_options());
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    input_.take(in);
    pump(ctx);
  }

  void stop(vita::Context& ctx) override {
    input_.end_of_stream();
    pump(ctx);
  }

 private:
  void pump(vita::Context& ctx) {
    while (!input_.segments.empty()) {
      auto& seg = input_.segments.front();
      const double available_s = input_.audio.end_s();
      // The last segment of an ended stream: its final carries the stream's end mark.
      const bool last = input_.segments.stream_ended() && input_.segments.size() == 1;
      if (seg.end_s && available_s >= *seg.end_s + post_roll_s_ - 1e-9) {
        transcribe(ctx, seg.start_s, *seg.end_s, false, last);
        input_.segments.pop(*seg.end_s);
      } else if (seg.end_s && input_.segments.stream_ended()) {
        // The stream ended before the segment's end and post-roll: what audio there is goes.
        transcribe(ctx, seg.start_s, *seg.end_s, true, last);
        input_.segments.pop(*seg.end_s);
      } else if ((seg.end_s ? available_s : std::min(available_s, input_.segments.settled_s())) - seg.start_s >=
                 max_segment_s_) {
        // An endless segment (a noisy room the VAD never leaves) goes in pieces, once the VAD
        // has settled that it goes on that long (its end may merely be late).
        const double cut = seg.start_s + max_segment_s_;
        transcribe(ctx, seg.start_s, cut, false, false);
        seg.start_s = cut;
      } else {
        break;
      }
    }
    double needed = input_.audio.end_s();
    if (!input_.segments.empty()) needed = std::max(0.0, input_.segments.front().start_s - pre_roll_s_);
    input_.audio.trim(input_.audio.sample_at(needed));
  }

  void transcribe(vita::Context& ctx, double start_s, double end_s, bool by_stream_end, bool last) {
    input_.audio.copy(input_.audio.sample_at(std::max(0.0, start_s - pre_roll_s_)),
                      input_.audio.sample_at(end_s + post_roll_s_), pcm_);
    std::vector<oa::FormField> fields = {
        {"file", vita::audio::wav_bytes(pcm_, input_.audio.rate()), "speech.wav", "audio/wav"},
        {"model", model_, "", ""},
        {"response_format", response_format_, "", ""}};
    if (!language_.empty()) fields.push_back({"language", language_, "", ""});
    if (!prompt_.empty()) fields.push_back({"prompt", prompt_, "", ""});
    if (response_format_ == "verbose_json") fields.push_back({"timestamp_granularities[]", "word", "", ""});
    const oa::MultipartForm form = oa::multipart_form(fields);

    vita::http::Request request;
    request.url = endpoint_->url("/audio/transcriptions");
    for (auto& h : endpoint_->headers())
      if (h.first != "Content-Type") request.headers.push_back(h);
    request.headers.emplace_back("Content-Type", form.content_type);
    request.body = form.body;
    request.timeout = timeout_;
    const auto t0 = std::chrono::steady_clock::now();
    const vita::http::Response response = http_->send(request);
    const double request_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    oa::Transcription t;
    std::string error = oa::describe_failure(response, *endpoint_);
    if (error.empty()) {
      try {
        t = oa::parse_transcription_reply(response.body);
      } catch (const std::exception& e) {
        error = endpoint_->redact(e.what());
      }
    }
    if (!error.empty()) {
      ctx.log().warn("transcription of the speech at {:.2f}-{:.2f} s failed: {}", start_s, end_s, error);
      t = {};
    }

    vita::msg::Text text;
    text.text = t.text;
    text.is_final = true;
    // json replies carry no confidence: the message's default (1) says "not given".
    text.confidence = !error.empty() ? 0.0 : t.confidence.value_or(1.0);
    text.language = language_;
    text.start_ns = static_cast<std::int64_t>(std::llround(start_s * 1e9));
    text.end_ns = static_cast<std::int64_t>(std::llround(end_s * 1e9));
    vita::Message final_text = text.to_message();
    vita::audio::write_mark(final_text, vita::audio::StreamMark{last, ""});
    ctx.publish("text", std::move(final_text));

    // Word times come relative to the file sent, which starts pre_roll before the segment.
    const double file_start_s =
        static_cast<double>(input_.audio.sample_at(std::max(0.0, start_s - pre_roll_s_))) / input_.audio.rate();
    nlohmann::json words = nlohmann::json::array();
    for (const auto& w : t.words)
      words.push_back({{"word", w.word}, {"start_s", file_start_s + w.start_s}, {"end_s", file_start_s + w.end_s}});
    vita::msg::Record r;
    r.fields = {{"text", t.text},
                {"confidence", t.confidence ? nlohmann::json(*t.confidence) : nlohmann::json(nullptr)},
                {"start_s", start_s},
                {"end_s", end_s},
                {"audio_s", static_cast<double>(pcm_.size()) / input_.audio.rate()},
                {"request_s", request_s},
                {"end_of_stream", by_stream_end},
                {"words", std::move(words)}};
    if (!error.empty()) r.fields["error"] = error;
    ctx.publish("transcripts", r.to_message());
  }

  std::unique_ptr<oa::Endpoint> endpoint_;
  std::unique_ptr<vita::http::Client> http_;
  std::string model_, response_format_, language_, prompt_;
  std::chrono::milliseconds timeout_{10000};
  vita::audio::RecogniserInput input_;
  std::vector<std::int16_t> pcm_;
  double pre_roll_s_ = 0.2, post_roll_s_ = 0.15, max_segment_s_ = 30;
};

}  // namespace

VITA_PLUGIN(OpenAiStt)
