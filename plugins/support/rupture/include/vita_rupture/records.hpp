// VITA's own session records as recordings of the data set (`vita rupture-data from-records`):
// the per-second features utility.session keeps for a study with record_features = true
// (features-audio.csv, features-face.csv), labelled by an annotator's spans.
#pragma once
#include "vita_rupture/data.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace vita::rupture {

// One labelled span: the coachee, optionally the session (its record's directory name, e.g.
// week1-20261224T101500Z, or week<N> when the coachee has one session that week), and its
// start and end in session seconds (since the session's begin, as the record's session_s).
struct Span {
  std::string subject, session;
  double start_s = 0, end_s = 0;
  std::size_t line = 0;  // in the labels file
};

// Reads a labels file: a header with subject, start_s and end_s (and optionally session), in
// any order, then one span per line. Throws DataError naming the file, line and column.
std::vector<Span> load_spans(const std::filesystem::path& file);

// A session's record directory (it has session.json): <records>/<coachee>/<session>/.
struct SessionRecord {
  std::filesystem::path dir;
  std::string subject;  // the coachee: the parent directory's name
  std::string session;  // the directory's own name
};

// Every session record at or under `root` (a records directory, a coachee's, or one session's),
// in path order.
std::vector<SessionRecord> find_session_records(const std::filesystem::path& root);

// Whether a span names this session (its subject, and its session unless the span has none).
bool span_names(const Span& span, const SessionRecord& record);

// The session's features as one recording: its audio and its face rows in time order (each
// row holds one modality, the other's cells empty), labelled 1 inside a span of `spans` that
// names it. `rows_without_values` counts feature rows with an empty cell (a value the
// features node could not compute), kept as rows without that modality. A session without
// feature files gives a recording of no rows. Throws DataError for a feature file that lacks
// one of the names or holds a cell that is not a number.
Recording recording_from_session(const SessionRecord& record, const std::vector<Span>& spans,
                                 std::size_t* rows_without_values = nullptr);

}  // namespace vita::rupture
