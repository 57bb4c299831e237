// OpenFace CSV reading and the FeatureExtraction binary. Column layout and number formats:
// /work/shared/reference/formats.md section 2 (RecorderCSV.cpp of OpenFace 2.2).
#include "vita_face_action/openface_csv.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <charconv>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

namespace vita::face_action {

namespace fs = std::filesystem;

namespace {

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    cells.push_back(trim(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return cells;
}

}  // namespace

OpenFaceCsv read_openface_csv(const fs::path& file, long long face_id) {
  std::ifstream in(file);
  if (!in) throw CsvError(file.string() + ": cannot open the OpenFace CSV file");
  OpenFaceCsv csv;
  csv.file = file;
  std::string header;
  if (!std::getline(in, header)) throw CsvError(file.string() + ":1: empty file, expected OpenFace's CSV header");
  std::map<std::string, std::size_t, std::less<>> column;
  {
    const auto names = split(header);
    for (std::size_t i = 0; i < names.size(); ++i) column.emplace(std::string(names[i]), i);
  }
  auto find = [&](const std::string& name) -> std::optional<std::size_t> {
    auto it = column.find(name);
    if (it == column.end()) return std::nullopt;
    return it->second;
  };
  auto require = [&](const std::string& name, const char* why) {
    auto c = find(name);
    if (!c)
      throw CsvError(file.string() + ":1: no column '" + name + "' (" + why +
                     "); is this an OpenFace FeatureExtraction CSV? FaceLandmarkImg output has no timestamp");
    return *c;
  };
  const std::size_t c_timestamp = require("timestamp", "the frame's time");
  const std::size_t c_success = require("success", "whether the face was tracked");
  const auto c_frame = find("frame"), c_face = find("face_id"), c_conf = find("confidence");

  // The AUs: all 35 or none. A partial set means a different tool or a damaged file.
  std::vector<std::size_t> c_aus;
  std::vector<std::string> missing;
  for (const auto& name : feature_names()) {
    if (auto c = find(name)) c_aus.push_back(*c);
    else missing.push_back(name);
  }
  if (!c_aus.empty() && !missing.empty())
    throw CsvError(file.string() + ":1: has some AU columns but not " + missing.front() + " (" +
                   std::to_string(missing.size()) + " of 35 missing); VITA needs all 35 (OpenFace 2.2, -aus)");
  csv.has_aus = missing.empty();

  std::vector<std::size_t> c_x, c_y;
  for (std::size_t i = 0; i < kLandmarkCount; ++i) {
    auto x = find("x_" + std::to_string(i)), y = find("y_" + std::to_string(i));
    if (x && y) c_x.push_back(*x), c_y.push_back(*y);
  }
  if (!c_x.empty() && c_x.size() != kLandmarkCount)
    throw CsvError(file.string() + ":1: has " + std::to_string(c_x.size()) +
                   " of the 68 landmark column pairs x_i, y_i");
  csv.has_landmarks = c_x.size() == kLandmarkCount;
  const auto c_rx = find("pose_Rx"), c_ry = find("pose_Ry"), c_rz = find("pose_Rz");
  csv.has_pose = c_rx && c_ry && c_rz;

  std::string line;
  std::size_t line_no = 1;
  const auto header_cells = split(header);
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const auto cells = split(line);
    if (cells.size() != header_cells.size())
      throw CsvError(file.string() + ":" + std::to_string(line_no) + ": " + std::to_string(cells.size()) +
                     " values, the header has " + std::to_string(header_cells.size()) + " columns");
    auto number = [&](std::size_t c) {
      const auto cell = cells[c];
      double v = 0;
      const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      if (ec != std::errc() || end != cell.data() + cell.size())
        throw CsvError(file.string() + ":" + std::to_string(line_no) + ": column '" + std::string(header_cells[c]) +
                       "': expected a number, got \"" + std::string(cell) + "\"");
      return v;
    };
    OpenFaceRow row;
    row.line = line_no;
    row.face_id = c_face ? static_cast<long long>(number(*c_face)) : 0;
    if (row.face_id != face_id) continue;
    row.frame = c_frame ? static_cast<long long>(number(*c_frame)) : static_cast<long long>(csv.rows.size() + 1);
    row.timestamp = number(c_timestamp);
    row.confidence = c_conf ? number(*c_conf) : 1.0;
    row.success = number(c_success) >= 0.5;
    if (csv.has_aus) {
      ActionFeatures f{};
      for (std::size_t i = 0; i < kFeatureCount; ++i) f[i] = number(c_aus[i]);
      row.aus = f;
    }
    if (csv.has_landmarks) {
      Landmarks l{};
      for (std::size_t i = 0; i < kLandmarkCount; ++i) l[i] = {number(c_x[i]), number(c_y[i])};
      row.landmarks = l;
    }
    if (csv.has_pose) row.pose = {number(*c_rx), number(*c_ry), number(*c_rz), true};
    if (!csv.rows.empty() && row.timestamp < csv.rows.back().timestamp)
      throw CsvError(file.string() + ":" + std::to_string(line_no) + ": timestamp " + std::string(cells[c_timestamp]) +
                     " is earlier than the previous row's");
    csv.rows.push_back(std::move(row));
  }
  return csv;
}

fs::path find_executable(const std::string& name) {
  if (name.empty()) return {};
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? fs::path(name) : fs::path();
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) dir = ".";
    const fs::path candidate = fs::path(dir) / name;
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return {};
}

fs::path run_feature_extraction(const fs::path& executable, const fs::path& video, const fs::path& out_dir,
                                const std::vector<std::string>& extra_args) {
  fs::create_directories(out_dir);
  std::vector<std::string> args = {executable.string(), "-f",    video.string(), "-out_dir",
                                   out_dir.string(),    "-2Dfp", "-pose",        "-aus"};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  std::string command;
  for (const auto& a : args) command += (command.empty() ? "" : " ") + a;
  const fs::path log = out_dir / "FeatureExtraction.log";

  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("cannot start " + command + ": " + std::strerror(errno));
  if (pid == 0) {
    // The child: output to the log, then the program. Only async-signal-safe calls here.
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(args[0].c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  auto tail_of_log = [&] {
    std::ifstream in(log);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.size() > 800) text = "..." + text.substr(text.size() - 800);
    return text;
  };
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(
        command + " failed (" +
        (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status)) : std::string("killed by a signal")) +
        "): " + tail_of_log());
  const fs::path csv = out_dir / (video.stem().string() + ".csv");
  std::error_code ec;
  if (!fs::is_regular_file(csv, ec))
    throw std::runtime_error(command + " wrote no " + csv.string() + ": " + tail_of_log());
  return csv;
}

}  // namespace vita::face_action
