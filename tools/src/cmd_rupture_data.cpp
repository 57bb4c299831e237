// `vita rupture-data`: the interaction-rupture data set's files (docs/rupture.md). `synth`
// writes the synthetic set; `from-records` turns VITA's own session records into the same files.
#include "common.hpp"

#include <vita_rupture/records.hpp>
#include <vita_rupture/synth.hpp>

#include <charconv>
#include <cmath>
#include <iostream>

namespace vita::cli {
namespace {

namespace rupture = vita::rupture;

const char* kRuptureDataHelp = R"(vita rupture-data synth --out DIR [options]
vita rupture-data from-records RECORDS --labels LABELS.csv --out DIR

Writes the data files of interaction-rupture detection (docs/rupture.md: one CSV per
recording with the subject, time_s, the 25 eGeMAPS descriptors, the 35 OpenFace features and
a 0/1 label per row).

synth: a SYNTHETIC data set of the paper's shape, for tests and demos; it is not a model of
real ruptures (docs/rupture.md says what its signatures are). DIR gets one <subject>-r<n>.csv
per recording and a README.md saying so.
  --out DIR          where to write (created if needed); required
  --seed N           the same seed writes the same files; default 1
  --recordings N     default 100
  --minutes M        length of each recording; default 10
  --subjects N       recordings are dealt to N subjects in turn; default 25
  --rate N           rows per second; default 1 (as VITA's feature detectors publish)

from-records: one CSV per session record under RECORDS (a records directory, a coachee's,
or one session's) whose study kept its features (record_features = true: features-audio.csv,
features-face.csv), named <coachee>-<session>.csv. A row is 1 inside a span of LABELS.csv:
a header with subject, start_s and end_s (session seconds, since the session began), and
session (the record's directory name, or week<N>) where a coachee has several sessions.
  --labels FILE      the annotated spans; required
  --out DIR          where to write (created if needed); required

Exit codes: 0 written, 1 the files could not be written, 2 usage.
)";

bool parse_number(const std::string& s, double& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

int synth(const Args& args) {
  rupture::SynthOptions options;
  std::string out;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a != "--out" && a != "--seed" && a != "--recordings" && a != "--minutes" && a != "--subjects" && a != "--rate")
      return usage_error("unknown option '" + a + "'", kRuptureDataHelp);
    if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRuptureDataHelp);
    const std::string& v = args[++i];
    long long n = 0;
    double x = 0;
    if (a == "--out") {
      out = v;
    } else if (a == "--seed") {
      if (!parse_int(v, n) || n < 0)
        return usage_error("--seed must be an integer >= 0, got '" + v + "'", kRuptureDataHelp);
      options.seed = static_cast<std::uint64_t>(n);
    } else if (a == "--minutes") {
      if (!parse_number(v, x) || x <= 0 || x > 24 * 60)
        return usage_error("--minutes must be a number in (0, 1440], got '" + v + "'", kRuptureDataHelp);
      options.minutes = x;
    } else {
      if (!parse_int(v, n) || n < 1 || n > 100000)
        return usage_error(a + " must be an integer in [1, 100000], got '" + v + "'", kRuptureDataHelp);
      (a == "--recordings" ? options.recordings
       : a == "--subjects" ? options.subjects
                           : options.rows_per_second) = static_cast<int>(n);
    }
  }
  if (out.empty()) return usage_error("synth needs --out DIR", kRuptureDataHelp);
  if (options.rows_per_second > 100) return usage_error("--rate must be at most 100", kRuptureDataHelp);
  std::size_t written = 0;
  try {
    written = rupture::write_synthetic(options, out);
  } catch (const std::exception& e) {
    std::cerr << "vita rupture-data: " << e.what() << "\n";
    return kInvalid;
  }
  std::cout << "rupture-data: wrote " << written << " synthetic recordings (" << options.minutes << " min, "
            << options.rows_per_second << " row(s)/s, seed " << options.seed << ") to " << out
            << "; they are synthetic, not a model of real ruptures (docs/rupture.md)\n";
  return kOk;
}

int from_records(const Args& args) {
  std::string records, labels, out;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--labels" || a == "--out") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRuptureDataHelp);
      (a == "--labels" ? labels : out) = args[++i];
    } else if (a.rfind("--", 0) == 0 || !records.empty()) {
      return usage_error("unknown option '" + a + "'", kRuptureDataHelp);
    } else {
      records = a;
    }
  }
  if (records.empty()) return usage_error("from-records needs RECORDS", kRuptureDataHelp);
  if (labels.empty()) return usage_error("from-records needs --labels LABELS.csv", kRuptureDataHelp);
  if (out.empty()) return usage_error("from-records needs --out DIR", kRuptureDataHelp);
  try {
    const auto sessions = rupture::find_session_records(records);
    if (sessions.empty()) throw std::runtime_error(records + ": no session record (a directory with session.json)");
    const auto spans = rupture::load_spans(labels);
    // A span must name one session: a coachee's several sessions need its `session` column.
    for (const auto& span : spans) {
      std::vector<std::string> named;
      for (const auto& s : sessions)
        if (rupture::span_names(span, s)) named.push_back(s.session);
      if (named.size() > 1)
        throw rupture::DataError(labels, span.line, 0, "",
                                 "coachee " + span.subject + " has " + std::to_string(named.size()) + " sessions (" +
                                     named.front() + ", " + named[1] + (named.size() > 2 ? ", ..." : "") +
                                     "): give the span's session");
      if (named.empty())
        std::cerr << "vita rupture-data: " << labels << ":" << span.line << ": no session record of " << span.subject
                  << (span.session.empty() ? "" : " " + span.session) << " under " << records
                  << "; the span is not used\n";
    }
    std::filesystem::create_directories(out);
    std::size_t written = 0, rows = 0, positive = 0, without_features = 0, left_out = 0;
    for (const auto& s : sessions) {
      std::size_t incomplete = 0;
      const auto rec = rupture::recording_from_session(s, spans, &incomplete);
      left_out += incomplete;
      if (rec.rows() == 0) {
        ++without_features;
        continue;
      }
      rupture::write_recording(rec, std::filesystem::path(out) / (rec.id + ".csv"));
      ++written;
      rows += rec.rows();
      positive += static_cast<std::size_t>(std::count(rec.label.begin(), rec.label.end(), 1));
    }
    if (written == 0)
      throw std::runtime_error(records + ": none of its " + std::to_string(sessions.size()) +
                               " session records has features (a study keeps them with record_features = true)");
    std::cout << "rupture-data: wrote " << written << " recordings (" << rows << " rows, " << positive
              << " inside a span) to " << out;
    if (without_features) std::cout << "; " << without_features << " session records without features";
    if (left_out) std::cout << "; " << left_out << " feature rows with an empty value left out";
    std::cout << "\n";
  } catch (const std::exception& e) {
    std::cerr << "vita rupture-data: " << e.what() << "\n";
    return kInvalid;
  }
  return kOk;
}

int cmd_rupture_data(const Args& args) {
  if (args.empty()) return usage_error("rupture-data needs a subcommand: synth or from-records", kRuptureDataHelp);
  if (args[0] == "synth") return synth(args);
  if (args[0] == "from-records") return from_records(args);
  return usage_error("unknown subcommand '" + args[0] + "' (synth, from-records)", kRuptureDataHelp);
}

const CommandRegistration registration(
    {"rupture-data", "vita rupture-data synth --out DIR [--seed N] ... | from-records RECORDS --labels FILE --out DIR",
     kRuptureDataHelp, &cmd_rupture_data});

}  // namespace
}  // namespace vita::cli
