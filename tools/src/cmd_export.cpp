// `vita export`: session records (utility.session's directories) as one CSV row per turn,
// for pandas or R.
#include "common.hpp"

#include <vita/session_record.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

namespace vita::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* kExportHelp = R"(vita export RECORDS... --csv OUT

Finds every session record under the given directories (a directory holding session.json
and turns.jsonl, as utility.session writes them) and writes OUT with one row per turn:
coachee, week, exercise, session, turn, measured, speech_s, silence_s, valence, reward,
reward_for, action, action_index, forced, reason, q0..q2, s0..s10, ruptures, flagged_in,
flagged_out, latency_<stage>_ms, coachee_text, line, end_reason. Sessions come in path
order, turns in order. Empty cells mean "not there" (no valence, no action after the last
answer). end_reason is how the session ended (session.json's end_reason), "interrupted"
for a session that never ended (its process was killed, or the disk was too full to record
the end). A last line of turns.jsonl cut off by a crash is left out with a warning.

Exit codes: 0 written, 1 a record is unreadable (the file and line are named) or OUT cannot
be written, 2 usage.
)";

const std::vector<std::string> kStages = {"observe", "moderate_in", "decide", "generate", "moderate_out"};

std::string csv_cell(const json& v) {
  if (v.is_null()) return "";
  std::string text = v.is_string() ? v.get<std::string>() : v.dump();
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

const json& at_path(const json& j, std::initializer_list<const char*> keys) {
  static const json null_value;
  const json* v = &j;
  for (const char* k : keys) {
    if (!v->is_object() || !v->contains(k)) return null_value;
    v = &(*v)[k];
  }
  return *v;
}

std::vector<std::string> header() {
  std::vector<std::string> h = {"coachee",    "week",     "exercise",     "session", "turn",
                                "measured",   "speech_s", "silence_s",    "valence", "reward",
                                "reward_for", "action",   "action_index", "forced",  "reason"};
  for (int i = 0; i < 3; ++i) h.push_back("q" + std::to_string(i));
  for (int i = 0; i < 11; ++i) h.push_back("s" + std::to_string(i));
  for (const char* c : {"ruptures", "flagged_in", "flagged_out"}) h.push_back(c);
  for (const auto& s : kStages) h.push_back("latency_" + s + "_ms");
  h.push_back("coachee_text");
  h.push_back("line");
  h.push_back("end_reason");  // last, so that the columns before keep their places
  return h;
}

std::vector<json> row(const json& meta, const fs::path& session, const json& t) {
  const json& action = at_path(t, {"action"});
  std::vector<json> r = {meta.value("coachee", json()), meta.value("week", json()),    meta.value("exercise", json()),
                         session.filename().string(),   t.value("turn", json()),       t.value("measured", json()),
                         t.value("speech_s", json()),   t.value("silence_s", json()),  t.value("valence", json()),
                         t.value("reward", json()),     t.value("reward_for", json()), at_path(action, {"action"}),
                         at_path(action, {"index"}),    at_path(action, {"forced"}),   at_path(action, {"reason"})};
  const json& q = at_path(action, {"q_values"});
  for (std::size_t i = 0; i < 3; ++i) r.push_back(q.is_array() && i < q.size() ? q[i] : json());
  const json& state = at_path(t, {"state"});
  for (std::size_t i = 0; i < 11; ++i) r.push_back(state.is_array() && i < state.size() ? state[i] : json());
  r.push_back(t.value("ruptures", json()));
  r.push_back(at_path(t, {"moderation", "coachee", "flagged"}));
  r.push_back(at_path(t, {"moderation", "line", "flagged"}));
  for (const auto& s : kStages) r.push_back(at_path(t, {"latency_ms", s.c_str()}));
  r.push_back(t.value("coachee_text", json()));
  r.push_back(at_path(t, {"line", "text"}));
  r.push_back(record::end_reason(meta));
  return r;
}

int cmd_export(const Args& args) {
  std::vector<fs::path> roots;
  fs::path out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--csv") {
      if (i + 1 >= args.size()) return usage_error("--csv needs an output file", kExportHelp);
      out = args[++i];
    } else if (args[i].rfind("--", 0) == 0) {
      return usage_error("unknown option " + args[i], kExportHelp);
    } else {
      roots.emplace_back(args[i]);
    }
  }
  if (roots.empty() || out.empty()) return usage_error("vita export needs RECORDS and --csv OUT", kExportHelp);

  for (const auto& root : roots) {
    std::error_code ec;
    if (!fs::is_directory(root, ec)) {
      std::cerr << "vita: " << root.string() << " is not a directory\n";
      return kInvalid;
    }
  }
  const std::vector<fs::path> sessions = find_session_records(roots);

  std::ostringstream csv;
  const auto h = header();
  for (std::size_t i = 0; i < h.size(); ++i) csv << (i ? "," : "") << h[i];
  csv << "\n";
  std::size_t rows = 0, interrupted = 0;
  for (const auto& session : sessions) {
    json meta;
    record::JsonLines turns;
    try {
      meta = record::read_meta(session / "session.json");
      turns = record::read_json_lines(session / "turns.jsonl");
    } catch (const record::ReadError& e) {
      std::cerr << "vita: " << e.what() << "\n";
      return kInvalid;
    }
    if (!turns.torn.empty()) std::cerr << "vita: warning: " << turns.torn << "\n";
    if (record::end_reason(meta) == record::kInterrupted) ++interrupted;
    for (const auto& t : turns.lines) {
      if (!t.value.is_object()) {
        std::cerr << "vita: " << (session / "turns.jsonl").string() << ":" << t.number << ": expected a JSON object\n";
        return kInvalid;
      }
      const auto cells = row(meta, session, t.value);
      for (std::size_t i = 0; i < cells.size(); ++i) csv << (i ? "," : "") << csv_cell(cells[i]);
      csv << "\n";
      ++rows;
    }
  }
  std::ofstream file(out, std::ios::trunc);
  file << csv.str();
  if (!file.flush()) {
    std::cerr << "vita: cannot write " << out.string() << "\n";
    return kInvalid;
  }
  std::cerr << "vita: " << rows << " turns from " << sessions.size() << " sessions";
  if (interrupted) std::cerr << " (" << interrupted << " interrupted)";
  std::cerr << " written to " << out.string() << "\n";
  return kOk;
}

const CommandRegistration registration({"export", "vita export RECORDS... --csv OUT", kExportHelp, &cmd_export});

}  // namespace
}  // namespace vita::cli
