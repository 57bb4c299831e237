// Session records to recordings (records.hpp).
#include "vita_rupture/records.hpp"

#include "csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <optional>

namespace vita::rupture {

namespace fs = std::filesystem;
using detail::split;
using detail::trim;

namespace {

std::optional<double> parse_number(std::string_view cell) {
  double v = 0;
  const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  if (cell.empty() || r.ec != std::errc() || r.ptr != cell.data() + cell.size() || !std::isfinite(v))
    return std::nullopt;
  return v;
}

// The lines of a small text file, with its name for errors.
std::vector<std::string> read_lines(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw DataError(file.string(), 0, 0, "", "cannot be read");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  if (!lines.empty() && lines[0].rfind("\xEF\xBB\xBF", 0) == 0) lines[0].erase(0, 3);
  return lines;
}

// One modality's rows of a session: its times and values in `names` order.
struct FeatureRows {
  std::vector<double> time_s;
  std::vector<std::vector<double>> values;
  std::vector<char> complete;  // 0: a value was empty (not computed), so the row lacks the modality
};

FeatureRows read_feature_file(const fs::path& path, const std::vector<std::string>& names) {
  FeatureRows rows;
  const std::string file = path.string();
  const auto lines = read_lines(path);
  if (lines.empty()) return rows;
  const auto header = split(lines[0]);
  if (header.empty() || header[0] != "session_s")
    throw DataError(file, 1, 1, header.empty() ? "" : std::string(header[0]),
                    "expected session_s first (a session record's feature file, utility.session)");
  std::vector<std::size_t> column(names.size());
  for (std::size_t j = 0; j < names.size(); ++j) {
    const auto it = std::find(header.begin(), header.end(), names[j]);
    if (it == header.end())
      throw DataError(file, 1, 0, "",
                      "missing column " + names[j] + " (docs/rupture.md lists the features a recording needs)");
    column[j] = static_cast<std::size_t>(it - header.begin());
  }
  for (std::size_t i = 1; i < lines.size(); ++i) {
    if (trim(lines[i]).empty()) continue;
    const auto cells = split(lines[i]);
    if (cells.size() != header.size())
      throw DataError(file, i + 1, 0, "",
                      std::to_string(cells.size()) + " cells, expected " + std::to_string(header.size()));
    const auto t = parse_number(cells[0]);
    if (!t || *t < 0)
      throw DataError(file, i + 1, 1, "session_s", "expected seconds >= 0, got '" + std::string(cells[0]) + "'");
    std::vector<double> values(names.size(), 0.0);
    bool complete = true;
    for (std::size_t j = 0; j < names.size(); ++j) {
      const std::string_view cell = cells[column[j]];
      if (cell.empty()) {
        complete = false;
        continue;
      }
      const auto v = parse_number(cell);
      if (!v) throw DataError(file, i + 1, column[j] + 1, names[j], "not a number: '" + std::string(cell) + "'");
      values[j] = *v;
    }
    rows.time_s.push_back(*t);
    rows.values.push_back(std::move(values));
    rows.complete.push_back(complete ? 1 : 0);
  }
  return rows;
}

}  // namespace

std::vector<Span> load_spans(const fs::path& path) {
  const std::string file = path.string();
  const auto lines = read_lines(path);
  if (lines.empty() || trim(lines[0]).empty())
    throw DataError(file, 1, 0, "", "no header (expected subject,start_s,end_s)");
  const auto header = split(lines[0]);
  std::map<std::string, std::size_t> at;
  for (std::size_t c = 0; c < header.size(); ++c) {
    const std::string name(header[c]);
    if (name != "subject" && name != "session" && name != "start_s" && name != "end_s")
      throw DataError(file, 1, c + 1, name, "unknown column (expected subject, session, start_s, end_s)");
    if (!at.emplace(name, c).second) throw DataError(file, 1, c + 1, name, "the name is there twice");
  }
  for (const char* required : {"subject", "start_s", "end_s"})
    if (!at.count(required)) throw DataError(file, 1, 0, "", std::string("missing column ") + required);
  std::vector<Span> spans;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    if (trim(lines[i]).empty()) continue;
    const auto cells = split(lines[i]);
    if (cells.size() != header.size())
      throw DataError(file, i + 1, 0, "",
                      std::to_string(cells.size()) + " cells, expected " + std::to_string(header.size()));
    Span s;
    s.line = i + 1;
    s.subject = std::string(cells[at["subject"]]);
    if (s.subject.empty()) throw DataError(file, i + 1, at["subject"] + 1, "subject", "empty");
    if (at.count("session")) s.session = std::string(cells[at["session"]]);
    for (const char* key : {"start_s", "end_s"}) {
      const std::size_t c = at[key];
      const auto v = parse_number(cells[c]);
      if (!v || *v < 0)
        throw DataError(file, i + 1, c + 1, key, "expected seconds >= 0, got '" + std::string(cells[c]) + "'");
      (std::string(key) == "start_s" ? s.start_s : s.end_s) = *v;
    }
    if (s.end_s <= s.start_s) throw DataError(file, i + 1, at["end_s"] + 1, "end_s", "the span ends before it starts");
    spans.push_back(std::move(s));
  }
  return spans;
}

std::vector<SessionRecord> find_session_records(const fs::path& root) {
  std::vector<SessionRecord> found;
  auto take = [&](const fs::path& dir) {
    if (fs::is_regular_file(dir / "session.json"))
      found.push_back({dir, dir.parent_path().filename().string(), dir.filename().string()});
  };
  if (!fs::is_directory(root)) throw DataError(root.string(), 0, 0, "", "is not a directory");
  take(root);
  for (const auto& entry : fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied))
    if (entry.is_directory()) take(entry.path());
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.dir < b.dir; });
  return found;
}

bool span_names(const Span& span, const SessionRecord& record) {
  if (span.subject != record.subject) return false;
  if (span.session.empty() || span.session == record.session) return true;
  // week<N>: the directory's name begins with it and a '-' (week1-20261224T101500Z).
  return record.session.rfind(span.session + "-", 0) == 0;
}

Recording recording_from_session(const SessionRecord& record, const std::vector<Span>& spans,
                                 std::size_t* rows_without_values) {
  FeatureRows audio, face;
  if (fs::exists(record.dir / "features-audio.csv"))
    audio = read_feature_file(record.dir / "features-audio.csv", audio_names());
  if (fs::exists(record.dir / "features-face.csv"))
    face = read_feature_file(record.dir / "features-face.csv", face_names());

  // Both modalities' rows in time order; at the same time, audio first.
  struct Row {
    double t;
    bool is_audio;
    std::size_t index;
  };
  // A row with an empty value (one the features node could not compute) would be a row of
  // neither modality: it is left out and counted.
  std::vector<Row> order;
  std::size_t incomplete = 0;
  for (std::size_t i = 0; i < audio.time_s.size(); ++i)
    audio.complete[i] ? order.push_back({audio.time_s[i], true, i}) : void(++incomplete);
  for (std::size_t i = 0; i < face.time_s.size(); ++i)
    face.complete[i] ? order.push_back({face.time_s[i], false, i}) : void(++incomplete);
  std::stable_sort(order.begin(), order.end(), [](const Row& a, const Row& b) { return a.t < b.t; });

  Recording rec;
  rec.id = record.subject + "-" + record.session;
  rec.subject = record.subject;
  const auto n = static_cast<Eigen::Index>(order.size());
  rec.audio = Eigen::MatrixXd::Zero(n, static_cast<Eigen::Index>(kAudioFeatures));
  rec.face = Eigen::MatrixXd::Zero(n, static_cast<Eigen::Index>(kFaceFeatures));
  for (Eigen::Index r = 0; r < n; ++r) {
    const Row& row = order[static_cast<std::size_t>(r)];
    const FeatureRows& from = row.is_audio ? audio : face;
    Eigen::MatrixXd& into = row.is_audio ? rec.audio : rec.face;
    for (std::size_t j = 0; j < from.values[row.index].size(); ++j)
      into(r, static_cast<Eigen::Index>(j)) = from.values[row.index][j];
    rec.time_s.push_back(row.t);
    rec.has_audio.push_back(row.is_audio ? 1 : 0);
    rec.has_face.push_back(row.is_audio ? 0 : 1);
    const bool inside = std::any_of(spans.begin(), spans.end(), [&](const Span& s) {
      return span_names(s, record) && row.t >= s.start_s && row.t < s.end_s;
    });
    rec.label.push_back(inside ? 1 : 0);
  }
  if (rows_without_values) *rows_without_values = incomplete;
  return rec;
}

}  // namespace vita::rupture
