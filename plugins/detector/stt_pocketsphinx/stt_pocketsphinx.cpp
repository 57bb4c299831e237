// detector.stt_pocketsphinx: offline speech recognition with CMU PocketSphinx (Debian's
// pocketsphinx 0.8+5prealpha and its US English model).
//
// The recogniser does not decide where speech is: detector.vad does, and this node decodes
// exactly its segments. Each speech_start opens an utterance (a little earlier, `pre_roll_ms`,
// because the VAD's onset needs a few loud frames and soft consonants come before them), and the
// matching speech_end closes it `post_roll_ms` after the end of the last speech frame. Partial
// hypotheses go out while the segment is being decoded, one final transcript per segment after.
//
// Audio and VAD events arrive on two ports whose relative order is not kept, and a file may be
// read much faster than real time; so every decision is made in stream time (samples seen /
// rate, the VAD's own clock): the audio is kept for `buffer_s`, a segment starts at the sample
// its event names even when that audio came long ago, and a segment ends only once the audio up
// to its end has arrived.
//
// What is decoded must not depend on which port's messages came first either. An open segment
// (speech_start seen, speech_end not yet) is decoded only up to the VAD's latest `settled` mark
// plus the post-roll: the segment cannot end before that mark, so no audio past its end is
// ever decoded into it, however far ahead of the VAD the audio runs (a file read at full speed,
// or the VAD holding its audio while a turn waits for these words). The decoder is fed in
// fixed 100 ms steps from the utterance's first sample, so the same audio gives the same
// calls and the same words on a quiet machine and a busy one. At the audio's end an open
// segment waits for the VAD's final mark, which follows its last speech_end (a VAD that sends
// no such mark leaves it open until the pipeline stops); then it is decoded to its end at once,
// whatever the audio lacks of its post-roll fed as silence, and its final carries the stream's
// end mark, so that a turn waiting for these words ends on it.
#include <vita/vita.hpp>

#include <vita_audio/speech_segments.hpp>
#include <vita_audio/stream_marks.hpp>

#include <pocketsphinx.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <deque>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

// CPU time of the calling thread: the decoder's cost on one core, however busy the machine.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) / 1e9;
}

constexpr int kModelRate = 16000;      // the en-us acoustic model's rate
constexpr int kFramesPerSecond = 100;  // pocketsphinx's default feature frame rate (-frate)
// An open segment is fed in steps of this many samples from its first one (100 ms): where the
// steps fall depends only on the segment, never on how the audio was chunked or timed.
constexpr std::int64_t kFeedStep = kModelRate / 10;

struct Word {
  std::string word;
  double start_s = 0, end_s = 0, confidence = 0;
};

// Owns the decoder and its configuration (pocketsphinx's own reference counting, wrapped).
struct DecoderDeleter {
  void operator()(ps_decoder_t* ps) const { ps_free(ps); }
};

// "the(2)" is the dictionary's second pronunciation of "the"; the transcript wants the word.
std::string base_word(const char* w) {
  std::string s(w);
  if (auto paren = s.find('('); paren != std::string::npos && paren > 0) s.erase(paren);
  return s;
}

// Silence, sentence marks and the noise dictionary's fillers are not words someone said.
bool is_filler(const std::string& w) {
  return w.empty() || w == "<s>" || w == "</s>" || w == "<sil>" || w.front() == '[' || w.front() == '+';
}

class PocketsphinxStt final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.stt_pocketsphinx", vita::Kind::detector,
                     "Offline speech recognition (PocketSphinx, US English) of the VAD's speech segments");
    c.version = "0.1.0";
    vita::audio::declare_segment_contract(c, "decoded");
    c.output("text", "text",
             "Partial (final = false) and final transcripts per segment, confidence, start_ns/end_ns in stream time; "
             "the final that the stream's end completes carries end: true");
    c.output("transcripts", "record",
             "Per final: {text, confidence, start_s, end_s, audio_s, decode_s, decode_cpu_s, end_of_stream (the audio "
             "ended before the segment's end and post-roll), words: [{word, start_s, end_s, confidence}]}");
    c.param("model", vita::ParamType::path, "Acoustic model directory")
        .def("/usr/share/pocketsphinx/model/en-us/en-us");
    c.param("dictionary", vita::ParamType::path, "Pronunciation dictionary")
        .def("/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict");
    c.param("language_model", vita::ParamType::path, "N-gram language model (ARPA text or binary)")
        .def("/usr/share/pocketsphinx/model/en-us/en-us.lm.bin");
    c.param("grammar", vita::ParamType::path, "A JSGF grammar to decode with instead of the language model").def("");
    c.param("partial_interval_ms", vita::ParamType::integer, "Audio between partial transcripts (0: finals only)")
        .def(300)
        .range(0, 10000);
    c.param("language", vita::ParamType::string, "Language tag of the transcripts").def("en");
    return c;
  }

  void configure(const vita::Params& p) override {
    const auto model = p.get<std::string>("model");
    const auto dictionary = p.get<std::string>("dictionary");
    const auto lm = p.get<std::string>("language_model");
    const auto grammar = p.get<std::string>("grammar");
    require_exists("model", model, true);
    require_exists("dictionary", dictionary, false);
    if (grammar.empty()) {
      require_exists("language_model", lm, false);
    } else {
      require_exists("grammar", grammar, false);
    }
    const auto segments = vita::audio::read_segment_settings(p);
    pre_roll_s_ = segments.pre_roll_s;
    post_roll_s_ = segments.post_roll_s;
    partial_interval_ = p.get<long long>("partial_interval_ms") * kModelRate / 1000;
    max_segment_ = static_cast<std::int64_t>(segments.max_segment_s * kModelRate);
    input_.audio = vita::audio::SpeechAudio(kModelRate, segments.buffer_s);
    language_ = p.get<std::string>("language");

    // pocketsphinx logs every step of loading to stderr; VITA's log says what matters.
    cmd_ln_t* config = cmd_ln_init(nullptr, ps_args(), TRUE, "-hmm", model.c_str(), "-dict", dictionary.c_str(),
                                   "-logfn", "/dev/null", nullptr);
    if (!config) throw vita::ConfigError("model", "pocketsphinx refused its configuration (model " + model + ")");
    if (grammar.empty()) {
      cmd_ln_set_str_r(config, "-lm", lm.c_str());
    } else {
      cmd_ln_set_str_r(config, "-jsgf", grammar.c_str());
    }
    decoder_.reset(ps_init(config));
    cmd_ln_free_r(config);  // the decoder holds its own reference
    if (!decoder_) {
      const std::string what = grammar.empty() ? "language_model " + lm : "grammar " + grammar;
      throw vita::ConfigError(grammar.empty() ? "language_model" : "grammar",
                              "pocketsphinx could not load model " + model + ", dictionary " + dictionary + " and " +
                                  what + " (is one of them damaged or of another kind?)");
    }
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    input_.take(in);
    pump(ctx);
  }

  void stop(vita::Context& ctx) override {
    // The pipeline stops: what audio there is ends every open segment.
    input_.end_of_stream();
    pump(ctx);
  }

 private:
  static void require_exists(const std::string& key, const std::string& path, bool directory) {
    std::error_code ec;
    const bool ok = directory ? fs::is_directory(path, ec) : fs::is_regular_file(path, ec);
    if (!ok) {
      throw vita::ConfigError(
          key, key + " '" + path + "' is not " + (directory ? "a directory" : "a file") +
                   (path.rfind("/usr/share/pocketsphinx", 0) == 0 ? " (install Debian's pocketsphinx-en-us)" : ""));
    }
  }

  // Decodes whatever the audio and the events allow, in stream order.
  void pump(vita::Context& ctx) {
    while (true) {
      if (!in_utterance_) {
        if (input_.segments.empty()) break;
        begin_utterance(ctx);
      }
      auto& seg = input_.segments.front();
      std::optional<std::int64_t> end;
      if (seg.end_s) end = std::max(utt_begin_, input_.audio.sample_at(*seg.end_s + post_roll_s_));
      const bool stream_ended = input_.segments.stream_ended();
      std::int64_t limit = input_.audio.end();
      if (end) {
        // After the stream's end, the post-roll that the audio lacks is fed as silence: nothing
        // more was said, and the decoder hears the last word end as it would before a pause
        // (the words are those of the same audio with silence after it).
        limit = stream_ended ? *end : std::min(limit, *end);
      } else {
        // Open: up to what the VAD has settled (nothing without its marks), in whole steps.
        const std::int64_t settled = input_.segments.vad_settles()
                                         ? input_.audio.sample_at(input_.segments.settled_s() + post_roll_s_)
                                         : utt_begin_;
        limit = std::min(limit, settled);
      }
      if (!stream_ended && (!end || limit < *end))
        limit = std::max(fed_, utt_begin_ + (limit - utt_begin_) / kFeedStep * kFeedStep);
      // An endless segment (a noisy room the VAD never leaves) is cut into finals.
      const bool cut = limit - utt_begin_ >= max_segment_;
      if (cut) limit = utt_begin_ + max_segment_;
      feed(ctx, limit);
      const bool complete = (end && fed_ >= *end) || (stream_ended && fed_ >= input_.audio.end());
      if (complete || cut) {
        const double fed_s = static_cast<double>(fed_) / kModelRate;
        const double end_s = complete ? seg.end_s.value_or(fed_s) : fed_s;
        // Ended by the stream: the audio ran out before the segment's end and post-roll did.
        const bool by_stream_end = complete && (!end || fed_ > input_.audio.end());
        finish_utterance(ctx, end_s, by_stream_end, complete && stream_ended && input_.segments.size() == 1);
        if (complete) {
          input_.segments.pop(end_s);
        } else {
          seg.start_s = fed_s;  // the rest of it goes on
          continue_from_ = fed_;
        }
        continue;
      }
      break;
    }
    // Audio no segment can need any more goes; `buffer_s` is kept for late events.
    std::int64_t needed = input_.audio.end();
    if (in_utterance_) needed = fed_;
    else if (!input_.segments.empty())
      needed = input_.audio.sample_at(std::max(0.0, input_.segments.front().start_s - pre_roll_s_));
    input_.audio.trim(needed);
  }

  void begin_utterance(vita::Context& ctx) {
    const auto& seg = input_.segments.front();
    std::int64_t begin =
        continue_from_ ? *continue_from_ : input_.audio.sample_at(std::max(0.0, seg.start_s - pre_roll_s_));
    continue_from_.reset();
    if (begin < input_.audio.begin()) {
      ctx.log().warn("speech from {:.2f} s is no longer buffered (buffer_s); decoding from {:.2f} s", seg.start_s,
                     static_cast<double>(input_.audio.begin()) / kModelRate);
      begin = input_.audio.begin();
    }
    // A segment that starts where the previous one's post-roll ended must not decode it twice.
    begin = std::max(begin, last_fed_end_);
    if (ps_start_utt(decoder_.get()) < 0) throw std::runtime_error("pocketsphinx could not start an utterance");
    in_utterance_ = true;
    utt_begin_ = fed_ = begin;
    segment_start_s_ = seg.start_s;
    next_partial_ = begin + partial_interval_;
    last_partial_.clear();
    decode_time_ = std::chrono::steady_clock::duration::zero();
    decode_cpu_s_ = 0;
  }

  void feed(vita::Context& ctx, std::int64_t limit) {
    while (fed_ < limit) {
      std::int64_t upto = limit;
      if (partial_interval_ > 0) upto = std::min(upto, next_partial_);
      if (upto > fed_) {
        input_.audio.copy(fed_, upto, scratch_);
        scratch_.resize(static_cast<std::size_t>(upto - fed_), 0);  // past the stream's end: silence
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = thread_cpu_s();
        if (ps_process_raw(decoder_.get(), scratch_.data(), scratch_.size(), FALSE, FALSE) < 0)
          throw std::runtime_error("pocketsphinx failed to decode audio");
        decode_time_ += std::chrono::steady_clock::now() - t0;
        decode_cpu_s_ += thread_cpu_s() - c0;
        fed_ = upto;
      }
      if (partial_interval_ > 0 && fed_ >= next_partial_) {
        next_partial_ += partial_interval_;
        publish_partial(ctx);
      }
    }
  }

  void publish_partial(vita::Context& ctx) {
    int32 score = 0;
    const char* hyp = ps_get_hyp(decoder_.get(), &score);
    const std::string text = hyp ? hyp : "";
    if (text.empty() || text == last_partial_) return;
    last_partial_ = text;
    vita::msg::Text t;
    t.text = text;
    t.is_final = false;
    t.confidence = 0;  // unknown until the segment ends
    t.language = language_;
    t.start_ns = to_ns(segment_start_s_);
    t.end_ns = to_ns(static_cast<double>(fed_) / kModelRate);
    ctx.publish("text", t.to_message());
  }

  // `last`: no segment is left and no audio will come; the final carries the stream's end mark.
  void finish_utterance(vita::Context& ctx, double end_s, bool by_stream_end, bool last) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_s();
    if (ps_end_utt(decoder_.get()) < 0) throw std::runtime_error("pocketsphinx could not end an utterance");
    in_utterance_ = false;
    last_fed_end_ = fed_;
    std::vector<Word> words = read_words();
    decode_time_ += std::chrono::steady_clock::now() - t0;
    decode_cpu_s_ += thread_cpu_s() - c0;

    std::string text;
    double confidence_sum = 0;
    for (const auto& w : words) {
      if (!text.empty()) text += ' ';
      text += w.word;
      confidence_sum += w.confidence;
    }
    const double confidence = words.empty() ? 0.0 : confidence_sum / static_cast<double>(words.size());

    // Published even when nothing was recognised: a consumer waiting for this segment's
    // transcript (detector.vad's wait_for_transcript_ms) learns that it is done.
    vita::msg::Text t;
    t.text = text;
    t.is_final = true;
    t.confidence = confidence;
    t.language = language_;
    t.start_ns = to_ns(segment_start_s_);
    t.end_ns = to_ns(end_s);
    vita::Message final_text = t.to_message();
    vita::audio::write_mark(final_text, vita::audio::StreamMark{last, ""});
    ctx.publish("text", std::move(final_text));

    nlohmann::json list = nlohmann::json::array();
    for (const auto& w : words)
      list.push_back({{"word", w.word}, {"start_s", w.start_s}, {"end_s", w.end_s}, {"confidence", w.confidence}});
    vita::msg::Record r;
    r.fields = {{"text", text},
                {"confidence", confidence},
                {"start_s", segment_start_s_},
                {"end_s", end_s},
                {"audio_s", static_cast<double>(fed_ - utt_begin_) / kModelRate},
                {"decode_s", std::chrono::duration<double>(decode_time_).count()},
                {"decode_cpu_s", decode_cpu_s_},
                {"end_of_stream", by_stream_end},
                {"words", std::move(list)}};
    ctx.publish("transcripts", r.to_message());
  }

  // The best path's words with their times and posterior probabilities.
  std::vector<Word> read_words() {
    std::vector<Word> words;
    logmath_t* lmath = ps_get_logmath(decoder_.get());
    const double utt_start_s = static_cast<double>(utt_begin_) / kModelRate;
    // This pocketsphinx numbers frames on from one utterance to the next; the best path begins
    // at the utterance's first frame (with <s> or silence), which gives the offset.
    std::optional<int> first_frame;
    for (ps_seg_t* seg = ps_seg_iter(decoder_.get()); seg; seg = ps_seg_next(seg)) {
      int sf = 0, ef = 0;
      ps_seg_frames(seg, &sf, &ef);
      if (!first_frame) first_frame = sf;
      sf -= *first_frame;
      ef -= *first_frame;
      const std::string w = base_word(ps_seg_word(seg));
      if (is_filler(w)) continue;
      int32 ascr = 0, lscr = 0, lback = 0;
      const int32 posterior = ps_seg_prob(seg, &ascr, &lscr, &lback);
      Word word;
      word.word = w;
      word.start_s = utt_start_s + static_cast<double>(sf) / kFramesPerSecond;
      word.end_s = utt_start_s + static_cast<double>(ef + 1) / kFramesPerSecond;
      word.confidence = std::clamp(logmath_exp(lmath, posterior), 0.0, 1.0);
      words.push_back(std::move(word));
    }
    return words;
  }

  static std::int64_t to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

  std::unique_ptr<ps_decoder_t, DecoderDeleter> decoder_;
  vita::audio::RecogniserInput input_;
  std::vector<int16_t> scratch_;
  bool in_utterance_ = false;
  std::int64_t utt_begin_ = 0, fed_ = 0, next_partial_ = 0, last_fed_end_ = 0;
  std::optional<std::int64_t> continue_from_;
  double segment_start_s_ = 0;
  std::string last_partial_;
  std::chrono::steady_clock::duration decode_time_{};
  double decode_cpu_s_ = 0;

  double pre_roll_s_ = 0.2, post_roll_s_ = 0.15;
  std::int64_t partial_interval_ = 0, max_segment_ = 0;
  std::string language_ = "en";
};

}  // namespace

VITA_PLUGIN(PocketsphinxStt)
