#include "vita_exercise/answer.hpp"

namespace vita::exercise {

std::size_t answer_prefix(std::string_view text, std::size_t max_bytes) {
  if (max_bytes == 0 || text.size() <= max_bytes) return text.size();
  // A cut in the second half at a space keeps whole words; a text without one (a pasted
  // run of letters) is cut where no UTF-8 character is split.
  const std::size_t space = text.find_last_of(" \t\n", max_bytes);
  if (space != std::string_view::npos && space >= max_bytes / 2) return space;
  std::size_t cut = max_bytes;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return cut;
}

std::string answer_cut_warning(std::string_view what, std::size_t read, std::size_t length,
                               std::string_view parameter) {
  return std::string(what) + ": the answer has " + std::to_string(length) + " bytes; read only its first " +
         std::to_string(read) + " (" + std::string(parameter) + "; the session record keeps it whole)";
}

}  // namespace vita::exercise
