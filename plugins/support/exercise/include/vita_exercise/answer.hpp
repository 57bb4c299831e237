// How much of a coachee's answer a language back-end reads. A typed answer can be a pasted
// megabyte; the session records it whole, but a summary of a few words, the sentiment of the
// acknowledgement and an LLM prompt need far less, and reading all of it costs seconds (or,
// in a prompt, more tokens than the model takes). Both back-ends bound it the same way.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace vita::exercise {

// The default bound, in bytes: some 2,900 words, 20 minutes of speech, 30 times the longest
// answer of the study the generic model was trained on.
inline constexpr std::size_t kMaxAnswerBytes = 16 * 1024;

// How many bytes of `text` to read so that at most `max_bytes` are: all of it when it fits
// (or when `max_bytes` is 0, no bound), else up to the last space before the bound, or, for a
// text with no space there, the last whole UTF-8 character.
std::size_t answer_prefix(std::string_view text, std::size_t max_bytes);

// The warning a back-end logs when it read only part of an answer, naming the parameter.
std::string answer_cut_warning(std::string_view what, std::size_t read, std::size_t length, std::string_view parameter);

}  // namespace vita::exercise
