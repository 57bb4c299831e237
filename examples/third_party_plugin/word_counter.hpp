// example.word_counter: counts the words of each final transcript, keeps session totals and
// raises an event when the coachee mentions one of the watched words (for example the sleep
// and energy words a coach would want to follow up on).
//
// A complete, small third-party plugin: contract, parameters, lifecycle (this header),
// registration (plugin.cpp) and a unit test (test_word_counter.cpp), which includes this
// header to drive the node directly. docs/writing-a-plugin.md walks through it.
#pragma once

#include <vita/vita.hpp>

#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace example {

// Splits UTF-8 text into words: letters, digits and apostrophes inside a word. Bytes of
// multi-byte characters count as letters so "Müdigkeit" stays one word; case folding is
// ASCII-only, which is enough for a counter and needs no locale.
inline std::vector<std::string> split_words(const std::string& text, bool fold_case) {
  std::vector<std::string> words;
  std::string current;
  auto flush = [&] {
    while (!current.empty() && current.back() == '\'') current.pop_back();
    if (!current.empty()) words.push_back(current);
    current.clear();
  };
  for (unsigned char ch : text) {
    const bool ascii_alnum = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9');
    if (ascii_alnum || ch >= 0x80 || (ch == '\'' && !current.empty())) {
      current.push_back(fold_case && ch >= 'A' && ch <= 'Z' ? static_cast<char>(ch - 'A' + 'a')
                                                            : static_cast<char>(ch));
    } else {
      flush();
    }
  }
  flush();
  return words;
}

// Character count of a UTF-8 word (continuation bytes are not characters).
inline std::size_t length_of(const std::string& word) {
  return static_cast<std::size_t>(
      std::count_if(word.begin(), word.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

class WordCounter final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("example.word_counter", vita::Kind::detector,
                     "Word counts per turn and per session; events when watched words are said");
    c.version = "0.1.0";
    c.input("text", "text", "Transcripts or typed lines; partial transcripts are skipped");
    c.output("counts", "record", "Per turn: words, unique, counted, turn, session_words, top");
    c.output("mentions", "event", "label \"mention\" for each watched word in a turn");
    c.param("watch", vita::ParamType::string_list, "Words that raise a mention event").def(nlohmann::json::array());
    c.param("stop_words", vita::ParamType::string_list, "Words never counted (\"the\", \"and\", ...)")
        .def(nlohmann::json::array({"a", "an", "and", "the", "i", "to", "of", "it", "is", "was"}));
    c.param("min_length", vita::ParamType::integer, "Shorter words are not counted").def(1).range(1, 64);
    c.param("top_n", vita::ParamType::integer, "How many of the session's most frequent words to report")
        .def(5)
        .range(0, 100);
    c.param("ignore_case", vita::ParamType::boolean, "Count \"Tired\" and \"tired\" as one word").def(true);
    return c;
  }

  // Parameters arrive checked against the contract; what remains is what the contract
  // cannot say, such as a watched word that could never be counted.
  void configure(const vita::Params& p) override {
    ignore_case_ = p.get<bool>("ignore_case");
    min_length_ = p.get<std::size_t>("min_length");
    top_n_ = p.get<std::size_t>("top_n");
    stop_words_.clear();
    for (const auto& w : p.get<std::vector<std::string>>("stop_words"))
      for (auto& folded : split_words(w, ignore_case_)) stop_words_.insert(folded);
    watch_.clear();
    for (const auto& w : p.get<std::vector<std::string>>("watch")) {
      const auto folded = split_words(w, ignore_case_);
      if (folded.size() != 1) throw vita::ConfigError("watch", "watched entry \"" + w + "\" must be exactly one word");
      if (length_of(folded[0]) < min_length_ || stop_words_.count(folded[0]))
        throw vita::ConfigError("watch",
                                "watched word \"" + w + "\" would never be counted (min_length or stop_words)");
      watch_.insert(folded[0]);
    }
  }

  void start(vita::Context& ctx) override { ctx.log().info("counting words; watching {} word(s)", watch_.size()); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto text = vita::msg::Text::from_message(in.message);
    if (!text.is_final) return;
    ++turn_;

    const auto words = split_words(text.text, ignore_case_);
    std::map<std::string, int> turn_counts;
    for (const auto& w : words) {
      if (length_of(w) < min_length_ || stop_words_.count(w)) continue;
      ++turn_counts[w];
      ++session_counts_[w];
      ++session_words_;
    }

    int counted = 0;
    for (const auto& entry : turn_counts) counted += entry.second;
    vita::msg::Record r;
    r.fields = {{"turn", turn_},
                {"words", words.size()},
                {"counted", counted},
                {"unique", turn_counts.size()},
                {"session_words", session_words_},
                {"top", top_words()}};
    ctx.publish("counts", r.to_message());

    for (const auto& [w, n] : turn_counts) {
      if (!watch_.count(w)) continue;
      vita::msg::Event e;
      e.label = "mention";
      e.data = {{"word", w}, {"count", n}, {"session_count", session_counts_[w]}, {"turn", turn_}};
      ctx.publish("mentions", e.to_message());
    }
  }

  void stop(vita::Context& ctx) override {
    ctx.log().info("{} turn(s), {} counted word(s), {} distinct", turn_, session_words_, session_counts_.size());
  }

 private:
  nlohmann::json top_words() const {
    std::vector<std::pair<std::string, int>> all(session_counts_.begin(), session_counts_.end());
    // Ties by word, so the report is the same on every run.
    std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) {
      return a.second != b.second ? a.second > b.second : a.first < b.first;
    });
    nlohmann::json out = nlohmann::json::array();
    for (std::size_t i = 0; i < all.size() && i < top_n_; ++i)
      out.push_back({{"word", all[i].first}, {"count", all[i].second}});
    return out;
  }

  bool ignore_case_ = true;
  std::size_t min_length_ = 1;
  std::size_t top_n_ = 5;
  std::set<std::string> stop_words_;
  std::set<std::string> watch_;
  std::map<std::string, int> session_counts_;
  long long session_words_ = 0;
  int turn_ = 0;
};

}  // namespace example
