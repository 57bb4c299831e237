#include <vita_openai/sentences.hpp>

#include <array>
#include <cctype>

namespace vita::openai {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }

std::string trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && is_space(s[b])) ++b;
  while (e > b && is_space(s[e - 1])) --e;
  return std::string(s.substr(b, e - b));
}

// Length of the UTF-8 sequence at s[i] if it is one of `options` (each 3 bytes), 0 if
// not, and npos if s ends before it can be told.
std::size_t match3(std::string_view s, std::size_t i, std::initializer_list<const char*> options) {
  if (static_cast<unsigned char>(s[i]) != 0xE2) return 0;
  if (i + 2 >= s.size()) return std::string_view::npos;
  for (const char* o : options)
    if (s.compare(i, 3, o) == 0) return 3;
  return 0;
}

constexpr const char* kEllipsis = "\xE2\x80\xA6";
constexpr const char* kRightDoubleQuote = "\xE2\x80\x9D";
constexpr const char* kRightSingleQuote = "\xE2\x80\x99";

// Length of a sentence terminator at s[i], 0 if none, npos if undecidable yet.
std::size_t terminator(std::string_view s, std::size_t i) {
  const char c = s[i];
  if (c == '.' || c == '!' || c == '?') return 1;
  return match3(s, i, {kEllipsis});
}

std::size_t closer(std::string_view s, std::size_t i) {
  const char c = s[i];
  if (c == '"' || c == '\'' || c == ')' || c == ']') return 1;
  return match3(s, i, {kRightDoubleQuote, kRightSingleQuote});
}

// "Dr. Smith" and "e.g. a walk" keep going; the word is what precedes the final '.'.
bool is_abbreviation(std::string_view s, std::size_t dot) {
  std::size_t b = dot;
  while (b > 0 && !is_space(s[b - 1]) && s[b - 1] != '(' && s[b - 1] != '"') --b;
  std::string word;
  for (std::size_t k = b; k < dot; ++k)
    word.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(s[k]))));
  static const std::array<const char*, 11> known = {"mr", "mrs", "ms", "dr",  "prof", "st",
                                                    "jr", "sr",  "vs", "e.g", "i.e"};
  for (const char* k : known)
    if (word == k) return true;
  return false;
}

}  // namespace

std::vector<std::string> SentenceSplitter::push(std::string_view fragment) {
  buffer_.append(fragment);
  std::vector<std::string> out;
  auto emit = [&](std::size_t end) {
    std::string s = trim(std::string_view(buffer_).substr(0, end));
    buffer_.erase(0, end);
    if (!s.empty()) out.push_back(std::move(s));
  };
  std::size_t i = scan_;
  while (i < buffer_.size()) {
    const std::string_view b(buffer_);
    if (b[i] == '\n') {
      emit(i + 1);
      i = 0;
      continue;
    }
    std::size_t t = terminator(b, i);
    if (t == std::string_view::npos) break;  // half a UTF-8 character: wait for the rest
    if (t == 0) {
      ++i;
      continue;
    }
    const bool single_dot = b[i] == '.';
    const std::size_t dot = i;
    // "?!", "...", and closing quotes belong to the sentence they end.
    std::size_t j = i + t;
    bool undecided = false;
    while (j < b.size()) {
      std::size_t more = terminator(b, j);
      if (more == 0) more = closer(b, j);
      if (more == std::string_view::npos) {
        undecided = true;
        break;
      }
      if (more == 0) break;
      j += more;
    }
    if (undecided || j == b.size()) {
      i = dot;  // what follows decides; look again when more text arrives
      break;
    }
    if (!is_space(b[j]) || (single_dot && j == dot + 1 && is_abbreviation(b, dot))) {
      i = j;
      continue;
    }
    emit(j);
    i = 0;
  }
  scan_ = std::min(i, buffer_.size());
  return out;
}

std::string SentenceSplitter::finish() {
  std::string rest = trim(buffer_);
  buffer_.clear();
  scan_ = 0;
  return rest;
}

std::vector<std::string> split_sentences(std::string_view text) {
  SentenceSplitter s;
  auto out = s.push(text);
  if (auto rest = s.finish(); !rest.empty()) out.push_back(std::move(rest));
  return out;
}

}  // namespace vita::openai
