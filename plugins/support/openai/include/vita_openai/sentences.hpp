// Cuts streamed text into sentences as soon as each one is complete, so speech can start at
// the first sentence instead of after the whole reply. A sentence ends at . ! ? or an
// ellipsis (with any closing quotes or brackets) followed by white space, or at a line
// break. Common abbreviations ("Dr.", "e.g.") and decimals ("3.5") do not end one.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace vita::openai {

class SentenceSplitter {
 public:
  // Returns the sentences that this fragment completed (trimmed, never empty).
  std::vector<std::string> push(std::string_view fragment);
  // The rest of the text, once no more will come (empty if nothing is left).
  std::string finish();

 private:
  std::string buffer_;
  std::size_t scan_ = 0;  // everything before this was checked for a boundary
};

// The whole text at once, through the same rules.
std::vector<std::string> split_sentences(std::string_view text);

}  // namespace vita::openai
