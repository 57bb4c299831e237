// detector.text_stats: surface features of what the coachee said. In text mode the session
// has no audio, so the speech duration the policy needs is estimated from the word count at
// a typical conversational speaking rate.
#include <vita/vita.hpp>

#include <cctype>

namespace {

class TextStats final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.text_stats", vita::Kind::detector,
                     "Word, sentence and question counts and estimated speech duration of text");
    c.input("text", "text", "Final transcripts or typed lines (partials are ignored)");
    c.output("features", "features", "words, sentences, questions, characters, est_speech_s");
    c.offer("analyse", "text", "features", "The same features for one text, on request");
    c.param("words_per_minute", vita::ParamType::number,
            "Speaking rate for the duration estimate (conversational English is ~150)")
        .def(150.0)
        .range(30, 400);
    return c;
  }

  void configure(const vita::Params& p) override { wpm_ = p.get<double>("words_per_minute"); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    auto text = vita::msg::Text::from_message(in.message);
    if (!text.is_final) return;
    ctx.publish("features", analyse(text.text).to_message());
  }

  vita::Message on_request(vita::Context&, std::string_view, const vita::Message& request) override {
    return analyse(vita::msg::Text::from_message(request).text).to_message();
  }

 private:
  vita::msg::FeatureVector analyse(const std::string& s) const {
    double words = 0, sentences = 0, questions = 0;
    bool in_word = false;
    for (unsigned char ch : s) {
      const bool word_char = std::isalnum(ch) || ch == '\'' || ch >= 0x80;
      if (word_char && !in_word) ++words;
      in_word = word_char;
      if (ch == '.' || ch == '!' || ch == '?') ++sentences;
      if (ch == '?') ++questions;
    }
    if (sentences == 0 && words > 0) sentences = 1;  // an unpunctuated line is one sentence
    vita::msg::FeatureVector f;
    f.names = {"words", "sentences", "questions", "characters", "est_speech_s"};
    f.values.resize(5);
    f.values << words, sentences, questions, static_cast<double>(s.size()), words * 60.0 / wpm_;
    return f;
  }

  double wpm_ = 150.0;
};

}  // namespace

VITA_PLUGIN(TextStats)
