#include <vita/session_record.hpp>

#include <algorithm>
#include <fstream>
#include <iterator>

namespace vita::record {

namespace {

bool blank(std::string_view s) { return s.find_first_not_of(" \t\r") == std::string_view::npos; }

std::string read_all(const std::filesystem::path& file) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) throw ReadError(file.string() + ": is a directory");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ReadError(file.string() + ": cannot be read");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

JsonLines read_json_lines(const std::filesystem::path& file) {
  const std::string text = read_all(file);
  JsonLines out;
  std::size_t number = 0;
  for (std::size_t start = 0; start < text.size();) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    const std::string_view line(text.data() + start, end - start);
    ++number;
    start = end + 1;
    if (blank(line)) continue;
    try {
      out.lines.push_back({number, nlohmann::json::parse(line)});
    } catch (const nlohmann::json::exception& e) {
      const std::string where = file.string() + ":" + std::to_string(number) + ": ";
      // A line with its line end was written whole: what is wrong with it is no crash's doing.
      if (end < text.size()) throw ReadError(where + "not valid JSON: " + e.what());
      out.torn = where + "the last line is cut off (" + std::to_string(line.size()) +
                 " bytes, no line end: a crash or a full disk while it was written) and is left out";
    }
  }
  return out;
}

std::string end_reason(const nlohmann::json& meta) {
  const auto it = meta.find("end_reason");
  if (it == meta.end() || it->is_null()) return kInterrupted;
  return it->is_string() ? it->get<std::string>() : it->dump();
}

nlohmann::json read_meta(const std::filesystem::path& file) {
  const std::string text = read_all(file);
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw ReadError(file.string() + ": not valid JSON: " + e.what());
  }
  if (!meta.is_object()) throw ReadError(file.string() + ": expected a JSON object");
  return meta;
}

}  // namespace vita::record
