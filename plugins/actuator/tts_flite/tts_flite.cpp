// actuator.tts_flite: the robot's lines spoken offline with flite (Debian's flite, voices slt,
// rms, awb and kal). Each utterance is synthesised sentence by sentence, and each sentence's
// audio goes out as soon as it exists, so the first words leave before the last sentence has
// been synthesised. Before each sentence's audio, its phoneme and viseme timings are published
// for a robot face to move its mouth in step.
#include <vita/vita.hpp>

#include <vita_audio/speech_out.hpp>

#include <flite/flite.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <map>
#include <mutex>
#include <optional>

extern "C" {
cst_voice* register_cmu_us_slt(const char* voxdir);
cst_voice* register_cmu_us_rms(const char* voxdir);
cst_voice* register_cmu_us_awb(const char* voxdir);
cst_voice* register_cmu_us_kal(const char* voxdir);
}

namespace {

// flite keeps global state (its init, each voice's registration, lexicon caches) and does not
// say it is thread-safe, so two nodes of this plugin (the robot's voice and a simulated
// coachee's) take turns through one lock.
std::mutex& flite_lock() {
  static std::mutex lock;
  return lock;
}

cst_voice* voice_named(const std::string& name) {
  static std::map<std::string, cst_voice*> voices;
  std::lock_guard<std::mutex> guard(flite_lock());
  static const bool initialised = (flite_init(), true);
  (void)initialised;
  auto it = voices.find(name);
  if (it != voices.end()) return it->second;
  cst_voice* v = nullptr;
  if (name == "slt") v = register_cmu_us_slt(nullptr);
  if (name == "rms") v = register_cmu_us_rms(nullptr);
  if (name == "awb") v = register_cmu_us_awb(nullptr);
  if (name == "kal") v = register_cmu_us_kal(nullptr);
  if (v) voices[name] = v;
  return v;
}

// The 15 visemes of the MPEG-4 / Oculus set, from flite's US English phones.
const char* viseme_of(const std::string& phone) {
  static const std::map<std::string, const char*> table = {
      {"pau", "sil"}, {"p", "PP"},  {"b", "PP"},  {"m", "PP"},   {"f", "FF"},  {"v", "FF"},  {"th", "TH"},
      {"dh", "TH"},   {"t", "DD"},  {"d", "DD"},  {"k", "kk"},   {"g", "kk"},  {"ng", "kk"}, {"hh", "kk"},
      {"ch", "CH"},   {"jh", "CH"}, {"sh", "CH"}, {"zh", "CH"},  {"s", "SS"},  {"z", "SS"},  {"n", "nn"},
      {"l", "nn"},    {"r", "RR"},  {"er", "RR"}, {"axr", "RR"}, {"aa", "aa"}, {"ae", "aa"}, {"ah", "aa"},
      {"ax", "aa"},   {"ay", "aa"}, {"aw", "aa"}, {"eh", "E"},   {"ey", "E"},  {"ih", "ih"}, {"iy", "ih"},
      {"y", "ih"},    {"ao", "oh"}, {"ow", "oh"}, {"oy", "oh"},  {"uh", "ou"}, {"uw", "ou"}, {"w", "ou"},
  };
  auto it = table.find(phone);
  return it == table.end() ? "sil" : it->second;
}

// Splits at sentence ends (. ! ? followed by a space), keeping the punctuation.
std::vector<std::string> sentences_of(const std::string& text) {
  std::vector<std::string> out;
  std::string current;
  for (std::size_t i = 0; i < text.size(); ++i) {
    current += text[i];
    const bool end = (text[i] == '.' || text[i] == '!' || text[i] == '?') &&
                     (i + 1 == text.size() || text[i + 1] == ' ' || text[i + 1] == '\n');
    if (end) {
      if (current.find_first_not_of(" \n\t") != std::string::npos) out.push_back(current);
      current.clear();
    }
  }
  if (current.find_first_not_of(" \n\t") != std::string::npos) out.push_back(current);
  return out;
}

class TtsFlite final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.tts_flite", vita::Kind::actuator,
                     "Offline speech synthesis with flite: audio out, with phoneme and viseme timings");
    c.optional_input("utterance", "utterance", "The robot's lines to say (tree/say)");
    c.optional_input("text", "text", "Plain text to say, e.g. a simulated coachee's answers (final transcripts only)");
    c.output("audio", "audio", "The speech, marked with the utterance id; its last chunk carries end: true");
    c.output("timings", "event",
             "label phonemes, one per sentence before its audio: data {utterance, sentence, text, offset_s, "
             "seconds, phonemes [{phone, start_s, end_s}], visemes [{viseme, start_s, end_s}]}");
    c.param("voice", vita::ParamType::string, "flite voice").def("slt").one_of({"slt", "rms", "awb", "kal"});
    c.param("rate", vita::ParamType::integer, "Output rate (0: the voice's own, 16 kHz; kal 8 kHz)")
        .def(0)
        .range(0, 96000);
    c.param("chunk_ms", vita::ParamType::integer, "Duration of each audio chunk").def(50).range(5, 1000);
    c.param("speed", vita::ParamType::number, "Speaking rate relative to the voice's own").def(1.0).range(0.5, 2.0);
    c.param("stream_synthesis", vita::ParamType::boolean,
            "Publish a sentence's audio while flite synthesises it (flite's audio streaming), not after")
        .def(true);
    c.param("by_sentence", vita::ParamType::boolean,
            "Synthesise and send one sentence at a time (false: the whole line at once)")
        .def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    voice_name_ = p.get<std::string>("voice");
    voice_ = voice_named(voice_name_);
    if (!voice_) throw vita::ConfigError("voice", "flite has no voice '" + voice_name_ + "'");
    out_.emplace(static_cast<int>(p.get<long long>("rate")), static_cast<int>(p.get<long long>("chunk_ms")));
    speed_ = p.get<double>("speed");
    by_sentence_ = p.get<bool>("by_sentence");
    stream_synthesis_ = p.get<bool>("stream_synthesis");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (auto piece = vita::audio::line_to_say(in)) speak(ctx, *piece);
  }

 private:
  void speak(vita::Context& ctx, const vita::audio::LineToSay& piece) {
    const std::string& text = piece.text;
    const bool final = piece.final;
    auto& line = lines_.add(piece);
    const auto parts = by_sentence_ ? sentences_of(text) : std::vector<std::string>{text};
    for (std::size_t i = 0; i < parts.size(); ++i) {
      line.offset_s += say(ctx, line.utterance, line.sentences++, parts[i], line.offset_s,
                           final && i + 1 == parts.size(), line.said());
    }
    if (parts.empty() && final)
      out_->end_without_audio(vita::audio::ChunkedAudioOut::to_port(ctx, line.utterance, line.said()), 16000);
  }

  // One sentence on its way out: its timings once flite has them, then its samples as they come.
  struct Outgoing {
    TtsFlite* self = nullptr;
    vita::Context* ctx = nullptr;
    std::string id, text;
    int index = 0;
    double offset_s = 0;
    bool timings_sent = false;
    vita::audio::ChunkedAudioOut::Publish publish;
    std::size_t samples_in = 0;  // from flite, interleaved, at the voice's rate
    std::size_t phones = 0;

    void start(const cst_utterance* u, const cst_wave* w) {
      self->out_->begin(w->sample_rate, w->num_channels);
      // flite sizes the wave for the whole sentence before it fills it in, so its length is
      // known from the first part on.
      const double seconds = static_cast<double>(w->num_samples) / w->sample_rate;
      phones = self->publish_timings(*ctx, u, id, index, text, offset_s, seconds);
      timings_sent = true;
    }
    void add(const short* samples, std::size_t count) {
      samples_in += count;
      std::vector<float> in(count);
      for (std::size_t i = 0; i < count; ++i) in[i] = static_cast<float>(samples[i]) / 32768.0f;
      self->out_->add(in.data(), count, publish);
    }
  };

  // flite calls this while it synthesises (the voice's `streaming_info`): the first chunk of a
  // sentence leaves after its first part has been synthesised, not the whole sentence.
  static int on_flite_audio(const cst_wave* w, int start, int size, int, cst_audio_streaming_info* asi) {
    auto* out = static_cast<Outgoing*>(asi->userdata);
    if (!out->timings_sent) out->start(asi->utt, w);
    out->add(w->samples + static_cast<std::ptrdiff_t>(start) * w->num_channels,
             static_cast<std::size_t>(size) * static_cast<std::size_t>(w->num_channels));
    return CST_AUDIO_STREAM_CONT;
  }

  // The sentence's phones and visemes (durations are known before the waveform), published
  // before its audio; returns the number of phones.
  std::size_t publish_timings(vita::Context& ctx, const cst_utterance* u, const std::string& id, int index,
                              const std::string& text, double offset_s, double seconds) {
    nlohmann::json phonemes = nlohmann::json::array(), visemes = nlohmann::json::array();
    double start = 0;
    for (cst_item* s = relation_head(utt_relation(u, "Segment")); s; s = item_next(s)) {
      const std::string phone = item_feat_string(s, "name");
      const double end = item_feat_float(s, "end");
      phonemes.push_back({{"phone", phone}, {"start_s", offset_s + start}, {"end_s", offset_s + end}});
      const char* vis = viseme_of(phone);
      if (!visemes.empty() && visemes.back()["viseme"] == vis) {
        visemes.back()["end_s"] = offset_s + end;
      } else {
        visemes.push_back({{"viseme", vis}, {"start_s", offset_s + start}, {"end_s", offset_s + end}});
      }
      start = end;
    }
    vita::msg::Event timings;
    timings.label = "phonemes";
    timings.data = {{"utterance", id},      {"sentence", index},  {"text", text},         {"voice", voice_name_},
                    {"offset_s", offset_s}, {"seconds", seconds}, {"phonemes", phonemes}, {"visemes", visemes}};
    ctx.publish("timings", timings.to_message());
    return phonemes.size();
  }

  // Synthesises one sentence, publishing its timings and then its audio as flite makes it;
  // returns its duration.
  // `said` is the line so far, which its end mark carries.
  double say(vita::Context& ctx, const std::string& id, int index, const std::string& text, double offset_s, bool last,
             const nlohmann::json& said) {
    Outgoing out;
    out.self = this;
    out.ctx = &ctx;
    out.id = id;
    out.text = text;
    out.index = index;
    out.offset_s = offset_s;
    out.publish = vita::audio::ChunkedAudioOut::to_port(ctx, id, said);
    std::unique_lock<std::mutex> guard(flite_lock());
    feat_set_float(voice_->features, "duration_stretch", static_cast<float>(1.0 / speed_));
    if (stream_synthesis_) {
      cst_audio_streaming_info* asi = new_audio_streaming_info();
      asi->asc = &TtsFlite::on_flite_audio;
      asi->userdata = &out;
      feat_set(voice_->features, "streaming_info", audio_streaming_info_val(asi));
    }
    cst_utterance* u = flite_synth_text(text.c_str(), voice_);
    if (stream_synthesis_) feat_remove(voice_->features, "streaming_info");
    if (!u) throw std::runtime_error("flite could not synthesise: " + text);
    // Not streamed (or a voice that does not stream): the whole wave at once. Streamed: what
    // the last callback left out (flite's final frame).
    const cst_wave* w = utt_wave(u);
    if (!out.timings_sent) out.start(u, w);
    const std::size_t total = static_cast<std::size_t>(w->num_samples) * static_cast<std::size_t>(w->num_channels);
    if (out.samples_in < total) out.add(w->samples + out.samples_in, total - out.samples_in);
    delete_utterance(u);
    const double seconds = out_->finish(last, out.publish);
    guard.unlock();
    ctx.log().info("{} sentence {}: {:.2f} s, {} phones: {}", id, index, seconds, out.phones, text);
    return seconds;
  }

  std::string voice_name_;
  vita::audio::LineJoiner lines_{"tts-"};
  std::optional<vita::audio::ChunkedAudioOut> out_;
  cst_voice* voice_ = nullptr;
  double speed_ = 1.0;
  bool by_sentence_ = true, stream_synthesis_ = true;
};

}  // namespace

VITA_PLUGIN(TtsFlite)
