// Hand-made rupture CSV files for the tests: every feature of a row set to one value (or the
// face left empty), so the expected means and labels can be worked out by hand.
#pragma once

#include <vita_rupture/data.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace vita::test::rupture {

// A file's bytes, as a string ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline std::string header_line() {
  std::string line;
  for (const auto& name : vita::rupture::csv_header()) line += (line.empty() ? "" : ",") + name;
  return line + "\n";
}

// One row: audio feature j = audio + j, face feature j = face + j / 100 (or empty cells).
inline std::string row(const std::string& subject, const std::string& time, double audio, double face, int label,
                       bool with_face = true, bool with_audio = true) {
  std::string line = subject + "," + time;
  for (std::size_t j = 0; j < vita::rupture::kAudioFeatures; ++j)
    line += "," + (with_audio ? std::to_string(audio + static_cast<double>(j)) : std::string());
  for (std::size_t j = 0; j < vita::rupture::kFaceFeatures; ++j)
    line += "," + (with_face ? std::to_string(face + static_cast<double>(j) / 100.0) : std::string());
  return line + "," + std::to_string(label) + "\n";
}

}  // namespace vita::test::rupture
