// OpenFace 2.2 FeatureExtraction CSV files (formats.md section 2): the rows of one face, with
// the 35 AU columns in VITA's order and, when the file has them, the 2D landmarks and the head
// rotation. Also finds and runs the FeatureExtraction binary.
#pragma once

#include "vita_face_action/action_units.hpp"

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::face_action {

// Thrown for a file that is not a usable OpenFace CSV; the message names the file, the line
// and the column or value.
class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct OpenFaceRow {
  std::size_t line = 0;  // in the file, from 1 (the header is line 1)
  long long frame = 0;
  long long face_id = 0;
  double timestamp = 0;  // seconds into the video
  double confidence = 0;
  bool success = false;
  std::optional<ActionFeatures> aus;   // when the file has all 35 AU columns
  std::optional<Landmarks> landmarks;  // when it has x_0..x_67 and y_0..y_67
  HeadPose pose;                       // known when it has pose_Rx, pose_Ry, pose_Rz
};

struct OpenFaceCsv {
  std::filesystem::path file;
  bool has_aus = false;
  bool has_landmarks = false;
  bool has_pose = false;
  std::vector<OpenFaceRow> rows;  // of the requested face, in file order
};

// Reads `file`. Names and values are trimmed (builds differ in writing ", " or ","). Needs
// `timestamp` and `success`; rows of other faces than `face_id` are skipped (FeatureExtraction
// writes face 0 only; FaceLandmarkVidMulti several). Throws CsvError.
OpenFaceCsv read_openface_csv(const std::filesystem::path& file, long long face_id = 0);

// Where `name` is on PATH (or `name` itself when it contains a slash and is executable);
// empty when not found.
std::filesystem::path find_executable(const std::string& name);

// Runs `executable -f video -out_dir out_dir -2Dfp -pose -aus [extra...]` and returns the CSV
// it wrote (out_dir/<video stem>.csv). Throws std::runtime_error with the command, its exit
// status and the end of its output when it fails or writes no CSV.
std::filesystem::path run_feature_extraction(const std::filesystem::path& executable,
                                             const std::filesystem::path& video, const std::filesystem::path& out_dir,
                                             const std::vector<std::string>& extra_args);

}  // namespace vita::face_action
