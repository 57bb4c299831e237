// The per-recording CSV files: reading with every refusal named by file, line and column,
// and writing in the same format (docs/rupture.md, "Data format").
#include "vita_rupture/data.hpp"

#include "csv.hpp"

#include <vita_atomic_file/write.hpp>

#include <vita_face_action/action_units.hpp>
#include <vita_speech/egemaps.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

namespace vita::rupture {

namespace fs = std::filesystem;
using detail::split;
using detail::trim;

const std::vector<std::string>& audio_names() {
  static const std::vector<std::string> names(speech::lld_names().begin(), speech::lld_names().end());
  return names;
}

const std::vector<std::string>& face_names() { return face_action::feature_names(); }

const std::vector<std::string>& csv_header() {
  static const std::vector<std::string> header = [] {
    std::vector<std::string> h = {"subject", "time_s"};
    h.insert(h.end(), audio_names().begin(), audio_names().end());
    h.insert(h.end(), face_names().begin(), face_names().end());
    h.push_back("label");
    return h;
  }();
  return header;
}

namespace {

std::string describe(const std::string& file, std::size_t line, std::size_t column, const std::string& name,
                     const std::string& reason) {
  std::string where = file + ":" + std::to_string(line) + ": ";
  if (column) where += "column " + std::to_string(column) + " (" + name + "): ";
  return where + reason;
}

// What each header position holds: subject, time, label, or a feature of one modality.
enum class Kind { subject, time, label, audio, face };
struct Slot {
  Kind kind;
  std::size_t feature = 0;  // within its modality
};

}  // namespace

DataError::DataError(std::string file, std::size_t line, std::size_t column, std::string column_name,
                     const std::string& reason)
    : std::runtime_error(describe(file, line, column, column_name, reason)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      column_name_(std::move(column_name)) {}

Recording load_recording(const fs::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(file, 0, 0, "", "cannot be read");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();

  Recording rec;
  rec.file = file;
  rec.id = path.stem().string();

  std::size_t pos = 0, line_no = 0;
  auto next_line = [&](std::string_view& line) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    line = std::string_view(text).substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    return true;
  };

  // The header: every name known, none twice, none missing; the order is free.
  std::string_view header_line;
  if (!next_line(header_line) || trim(header_line).empty())
    throw DataError(file, 1, 0, "", "no header (expected " + std::to_string(csv_header().size()) + " column names)");
  if (header_line.substr(0, 3) == "\xEF\xBB\xBF") header_line.remove_prefix(3);  // a UTF-8 byte order mark
  std::map<std::string, Slot, std::less<>> known = {
      {"subject", {Kind::subject}}, {"time_s", {Kind::time}}, {"label", {Kind::label}}};
  for (std::size_t j = 0; j < kAudioFeatures; ++j) known[audio_names()[j]] = {Kind::audio, j};
  for (std::size_t j = 0; j < kFaceFeatures; ++j) known[face_names()[j]] = {Kind::face, j};
  const auto names = split(header_line);
  std::vector<Slot> slots;
  std::vector<std::string> column_names;
  std::map<std::string, std::size_t, std::less<>> seen;
  for (std::size_t c = 0; c < names.size(); ++c) {
    const std::string name(names[c]);
    const auto it = known.find(name);
    if (it == known.end())
      throw DataError(file, 1, c + 1, name,
                      "unknown column (docs/rupture.md lists the " + std::to_string(csv_header().size()) + " names)");
    if (!seen.emplace(name, c).second)
      throw DataError(file, 1, c + 1, name,
                      "the name is there twice (also column " + std::to_string(seen[name] + 1) + ")");
    slots.push_back(it->second);
    column_names.push_back(name);
  }
  for (const auto& name : csv_header())
    if (!seen.count(name)) throw DataError(file, 1, 0, "", "missing column " + name);

  std::vector<std::vector<double>> audio_rows, face_rows;
  const std::size_t columns = slots.size();
  std::string_view line;
  std::vector<double> audio(kAudioFeatures), face(kFaceFeatures);
  while (next_line(line)) {
    if (trim(line).empty()) continue;  // blank lines carry nothing
    const auto cells = split(line);
    if (cells.size() != columns)
      throw DataError(file, line_no, 0, "",
                      std::to_string(cells.size()) + " cells, expected " + std::to_string(columns));
    auto fail = [&](std::size_t c, const std::string& reason) {
      throw DataError(file, line_no, c + 1, column_names[c], reason);
    };
    auto number = [&](std::size_t c) {
      const std::string_view cell = cells[c];
      double v = 0;
      const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      if (r.ec != std::errc() || r.ptr != cell.data() + cell.size())
        fail(c, "not a number: '" + std::string(cell) + "'");
      if (!std::isfinite(v)) fail(c, "NaN or infinite: '" + std::string(cell) + "'");
      return v;
    };
    // A modality is present when its cells all hold numbers, missing when they are all empty.
    std::size_t audio_empty = 0, face_empty = 0, first_empty_audio = columns, first_empty_face = columns;
    for (std::size_t c = 0; c < columns; ++c) {
      if (slots[c].kind == Kind::audio) {
        if (cells[c].empty()) ++audio_empty, first_empty_audio = std::min(first_empty_audio, c);
      } else if (slots[c].kind == Kind::face) {
        if (cells[c].empty()) ++face_empty, first_empty_face = std::min(first_empty_face, c);
      }
    }
    const bool has_audio = audio_empty == 0, has_face = face_empty == 0;
    if (audio_empty == kAudioFeatures && face_empty == kFaceFeatures)
      throw DataError(file, line_no, 0, "", "no feature at all (every audio and face cell is empty)");
    if (audio_empty && !(audio_empty == kAudioFeatures))
      fail(first_empty_audio,
           "empty while other audio cells of the row hold values (leave all 25 empty when "
           "the audio is missing)");
    if (face_empty && !(face_empty == kFaceFeatures))
      fail(first_empty_face,
           "empty while other face cells of the row hold values (leave all 35 empty when the "
           "face is missing)");
    std::fill(audio.begin(), audio.end(), 0.0);
    std::fill(face.begin(), face.end(), 0.0);
    double time = 0;
    int label = 0;
    for (std::size_t c = 0; c < columns; ++c) {
      switch (slots[c].kind) {
        case Kind::subject: {
          const std::string subject(cells[c]);
          if (subject.empty()) fail(c, "empty; every row names its subject");
          if (subject.find('"') != std::string::npos) fail(c, "quotes are not allowed in a subject id");
          if (rec.time_s.empty() && rec.subject.empty()) {
            rec.subject = subject;
          } else if (subject != rec.subject) {
            fail(c, "subject '" + subject + "' where the file's earlier rows have '" + rec.subject +
                        "' (one recording is one subject)");
          }
          break;
        }
        case Kind::time:
          if (cells[c].empty()) fail(c, "empty; every row has its time");
          time = number(c);
          // Seconds from the recording's start; the bound keeps resampling's seconds few.
          if (time < 0 || time > kMaxTime_s)
            fail(c, "time " + std::string(cells[c]) + " s is not between 0 and " +
                        std::to_string(static_cast<long>(kMaxTime_s)) + " s (a week) from the recording's start");
          if (!rec.time_s.empty() && time < rec.time_s.back()) {
            std::ostringstream m;
            m << "time " << time << " s is before the previous row's " << rec.time_s.back() << " s";
            fail(c, m.str());
          }
          break;
        case Kind::label: {
          if (cells[c].empty()) fail(c, "empty; the label is 0 or 1");
          const double v = number(c);
          if (v != 0.0 && v != 1.0) fail(c, "the label must be 0 or 1, got '" + std::string(cells[c]) + "'");
          label = v == 1.0 ? 1 : 0;
          break;
        }
        case Kind::audio:
          if (has_audio) audio[slots[c].feature] = number(c);
          break;
        case Kind::face:
          if (has_face) face[slots[c].feature] = number(c);
          break;
      }
    }
    rec.time_s.push_back(time);
    rec.label.push_back(label);
    rec.has_audio.push_back(has_audio ? 1 : 0);
    rec.has_face.push_back(has_face ? 1 : 0);
    audio_rows.push_back(audio);
    face_rows.push_back(face);
  }
  if (rec.time_s.empty()) throw DataError(file, 0, 0, "", "no rows after the header");
  const auto n = static_cast<Eigen::Index>(rec.time_s.size());
  rec.audio.resize(n, static_cast<Eigen::Index>(kAudioFeatures));
  rec.face.resize(n, static_cast<Eigen::Index>(kFaceFeatures));
  for (Eigen::Index i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < kAudioFeatures; ++j)
      rec.audio(i, static_cast<Eigen::Index>(j)) = audio_rows[static_cast<std::size_t>(i)][j];
    for (std::size_t j = 0; j < kFaceFeatures; ++j)
      rec.face(i, static_cast<Eigen::Index>(j)) = face_rows[static_cast<std::size_t>(i)][j];
  }
  return rec;
}

std::vector<Recording> load_directory(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw DataError(dir.string(), 0, 0, "", "not a directory");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().extension() == ".csv") files.push_back(entry.path());
  if (files.empty()) throw DataError(dir.string(), 0, 0, "", "no .csv files in it");
  std::sort(files.begin(), files.end());
  std::vector<Recording> all;
  all.reserve(files.size());
  for (const auto& f : files) all.push_back(load_recording(f));
  return all;
}

namespace {

void append_number(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 6);
  out.append(buf, r.ptr);
}

}  // namespace

void write_recording(const Recording& rec, const fs::path& file) {
  const std::size_t n = rec.rows();
  if (rec.label.size() != n || rec.has_audio.size() != n || rec.has_face.size() != n ||
      static_cast<std::size_t>(rec.audio.rows()) != n || static_cast<std::size_t>(rec.face.rows()) != n ||
      rec.audio.cols() != static_cast<Eigen::Index>(kAudioFeatures) ||
      rec.face.cols() != static_cast<Eigen::Index>(kFaceFeatures))
    throw std::runtime_error(file.string() + ": the recording's rows and columns do not agree");
  std::string out;
  out.reserve(n * 400 + 2000);
  for (std::size_t c = 0; c < csv_header().size(); ++c) out += (c ? "," : "") + csv_header()[c];
  out += '\n';
  for (std::size_t i = 0; i < n; ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    out += rec.subject;
    out += ',';
    append_number(out, rec.time_s[i]);
    for (Eigen::Index j = 0; j < rec.audio.cols(); ++j) {
      out += ',';
      if (rec.has_audio[i]) append_number(out, rec.audio(row, j));
    }
    for (Eigen::Index j = 0; j < rec.face.cols(); ++j) {
      out += ',';
      if (rec.has_face[i]) append_number(out, rec.face(row, j));
    }
    out += rec.label[i] ? ",1\n" : ",0\n";
  }
  atomic_file::write_file(file, out);
}

}  // namespace vita::rupture
