// The rupture data set's per-recording CSV files (docs/rupture.md, "Data format"): one row per
// frame or per second, with the subject, the time, the 25 eGeMAPS descriptors under openSMILE's
// names, the 35 OpenFace features and a 0/1 label. Reading refuses a bad file with its file,
// line and column.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::rupture {

inline constexpr std::size_t kAudioFeatures = 25;  // vita::speech::lld_names()
inline constexpr std::size_t kFaceFeatures = 35;   // vita::face_action::feature_names()
inline constexpr double kMaxTime_s = 7 * 86400.0;  // time_s runs from 0 to a week at most

// The feature columns, the one list of names the project has (vita_speech, vita_face_action).
const std::vector<std::string>& audio_names();
const std::vector<std::string>& face_names();
// The whole header in the order write_recording writes it:
// subject,time_s,<25 audio names>,<35 face names>,label.
const std::vector<std::string>& csv_header();

// A bad file: what() is "FILE:LINE: column N (NAME): reason" (line 0 when the file as a
// whole is at fault, no column part when no single column is).
class DataError : public std::runtime_error {
 public:
  DataError(std::string file, std::size_t line, std::size_t column, std::string column_name, const std::string& reason);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }      // 1-based; 0: the file as a whole
  std::size_t column() const { return column_; }  // 1-based; 0: no single column
  const std::string& column_name() const { return column_name_; }

 private:
  std::string file_;
  std::size_t line_, column_;
  std::string column_name_;
};

// One recording, row by row as its file holds it.
struct Recording {
  std::string file;     // where it was read from (empty when made in memory)
  std::string id;       // the file's name without .csv
  std::string subject;  // the same on every row
  std::vector<double> time_s;
  Eigen::MatrixXd audio;                  // rows x 25, audio_names() order; zeros where has_audio is 0
  Eigen::MatrixXd face;                   // rows x 35, face_names() order; zeros where has_face is 0
  std::vector<char> has_audio, has_face;  // 0 when the row's cells of that modality are all empty
  std::vector<int> label;                 // 0 or 1

  std::size_t rows() const { return time_s.size(); }
};

// Reads one file. Throws DataError (see docs/rupture.md for every rule).
Recording load_recording(const std::filesystem::path& file);
// Reads every *.csv directly in `dir`, in file-name order. Throws DataError when there is none.
std::vector<Recording> load_directory(const std::filesystem::path& dir);

// Writes a recording in the documented format (numbers with 6 significant digits, empty cells
// for a missing modality), to a temporary file renamed over `file`. Throws std::runtime_error.
void write_recording(const Recording& recording, const std::filesystem::path& file);

}  // namespace vita::rupture
