#include <vita_audio/turn.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <string_view>

namespace vita::audio {

namespace {

// Function words after which an English sentence cannot end, and fillers that announce more.
constexpr std::array<std::string_view, 44> kContinuations = {
    "and",   "but", "or",   "so",   "because", "cause", "since", "although", "though", "unless", "until",
    "while", "if",  "when", "then", "than",    "that",  "which", "who",      "whose",  "where",  "the",
    "a",     "an",  "to",   "of",   "with",    "for",   "in",    "on",       "at",     "from",   "by",
    "about", "my",  "your", "our",  "their",   "his",   "her",   "um",       "uh",     "erm",    "like"};

}  // namespace

bool ends_mid_sentence(const std::string& text) {
  std::size_t end = text.find_last_not_of(" \t\r\n");
  if (end == std::string::npos) return false;
  const char last = text[end];
  if (last == ',' || last == ';' || last == ':' || last == '-') return true;
  if (last == '.' || last == '!' || last == '?') return false;
  std::size_t begin = end + 1;
  while (begin > 0 && (std::isalpha(static_cast<unsigned char>(text[begin - 1])) || text[begin - 1] == '\'')) --begin;
  std::string word = text.substr(begin, end + 1 - begin);
  std::transform(word.begin(), word.end(), word.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return std::find(kContinuations.begin(), kContinuations.end(), word) != kContinuations.end();
}

void TurnTracker::speech_start(double t_s) {
  if (!open_) {
    open_ = true;
    onset_s_ = t_s;
    speech_sum_s_ = 0;
    segments_ = 0;
  }
  speaking_ = true;
  speech_start_s_ = t_s;
}

void TurnTracker::speech_end(double t_s, double duration_s) {
  if (!speaking_) return;
  speaking_ = false;
  speech_sum_s_ += duration_s;
  last_end_s_ = t_s;
  ++segments_;
}

void TurnTracker::transcript(const std::string& text, double end_s) {
  constexpr double kSlack = 1e-3;  // times cross the bus as whole nanoseconds
  if (end_s >= 0) {
    if (!open_ || end_s + kSlack < onset_s_) return;
    transcribed_until_s_ = std::max(transcribed_until_s_, end_s + kSlack);
    partial_.clear();
  }
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) return;
  if (!text_.empty()) text_ += ' ';
  text_ += text;
}

void TurnTracker::partial(const std::string& text) {
  if (open_) partial_ = text;
}

bool TurnTracker::transcript_pending() const {
  return opt_.await_transcript && open_ && !speaking_ && segments_ > 0 && transcribed_until_s_ < last_end_s_;
}

bool TurnTracker::waiting_for_transcript(double now_s) const {
  return transcript_pending() && now_s - last_end_s_ >= opt_.silence_s;
}

void TurnTracker::robot_done(double t_s) {
  // Speech that began before the robot finished (an overlap) keeps its own reference.
  if (!open_) reference_s_ = t_s;
}

std::optional<Turn> TurnTracker::advance(double now_s) {
  if (!open_ || speaking_) return std::nullopt;
  const double waited = now_s - last_end_s_;
  if (waited < opt_.silence_s || waiting_for_transcript(now_s)) return std::nullopt;
  // Without the final yet, the words recognised so far say whether the sentence goes on.
  const std::string latest = partial_.empty() ? text_ : text_ + " " + partial_;
  if (ends_mid_sentence(latest) && waited < opt_.mid_sentence_silence_s) return std::nullopt;
  return close(now_s, false);
}

std::optional<Turn> TurnTracker::finish(double now_s) {
  if (!open_) return std::nullopt;
  if (speaking_) speech_end(now_s, now_s - speech_start_s_);
  return close(now_s, true);
}

std::optional<Turn> TurnTracker::close(double now_s, bool at_end) {
  Turn t;
  t.text = text_;
  t.speech_s = speech_sum_s_;
  t.silence_s = std::max(0.0, onset_s_ - reference_s_);
  t.start_s = onset_s_;
  t.end_s = last_end_s_;
  t.ended_at_s = now_s;
  t.segments = segments_;
  t.mid_sentence = ends_mid_sentence(partial_.empty() ? text_ : text_ + " " + partial_);
  t.at_end_of_stream = at_end;
  open_ = false;
  speaking_ = false;
  text_.clear();
  partial_.clear();
  // A dropped blip leaves the reference where it was: the silence before the answer goes on.
  if (speech_sum_s_ < opt_.min_speech_s) return std::nullopt;
  reference_s_ = now_s;
  return t;
}

}  // namespace vita::audio
