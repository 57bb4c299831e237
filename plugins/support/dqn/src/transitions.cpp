#include <vita_dqn/transitions.hpp>

#include <vita/session_record.hpp>
#include <vita_dqn/model_file.hpp>

#include <nlohmann/json.hpp>

#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>

namespace vita::dqn {

namespace fs = std::filesystem;

namespace {

std::string trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return std::string(s);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(
        trim(std::string_view(line).substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return cells;
}

std::ifstream open(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw DataError(file.string() + ": no such file");
  if (fs::is_directory(file, ec)) throw DataError(file.string() + ": is a directory");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw DataError(file.string() + ": cannot be read");
  return in;
}

bool blank(const std::string& line) { return trim(line).empty(); }

// Data of the dialogue state are clipped to its bounds, as policy.dqn clips its inputs, so
// that one absurd value (a pasted answer "lasting" hours) neither trains the network nor
// stretches the input ranges the trained model records.
Dataset clipped_to_state_bounds(Dataset out, const fs::path& file) {
  const InputRanges& bounds = dialogue_state_bounds();
  if (out.state_dim != bounds.size()) return out;
  for (Transition& t : out.transitions)
    for (Eigen::VectorXd* s : {&t.state, &t.next_state})
      for (const auto& c : bounds.clip(*s))
        if (out.clipped++ == 0)
          out.clipped_example = file.string() + ": state[" + std::to_string(c.index) + "] (" +
                                dialogue_state_names()[static_cast<std::size_t>(c.index)] + ") " +
                                nlohmann::json(c.value).dump() + " clipped to " + nlohmann::json(c.to).dump();
  return out;
}

}  // namespace

Dataset load_csv(const fs::path& file, int actions) {
  auto in = open(file);
  Dataset out;
  const std::string name = file.string();
  auto fail = [&](std::size_t line, const std::string& what) -> void {
    throw DataError(name + ":" + std::to_string(line) + ": " + what);
  };
  std::string line;
  std::size_t lineno = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++lineno;
    if (blank(line) || trim(line)[0] == '#') continue;
    header = split(line);
    break;
  }
  if (header.empty()) throw DataError(name + ": empty file (expected a header s0..sK-1,action,reward,n0..nK-1,done)");
  // The header fixes the state size: s0..s{k-1}, action, reward, n0..n{k-1}, done.
  int k = 0;
  while (static_cast<std::size_t>(k) < header.size() && header[static_cast<std::size_t>(k)] == "s" + std::to_string(k))
    ++k;
  std::vector<std::string> expected;
  for (int i = 0; i < k; ++i) expected.push_back("s" + std::to_string(i));
  expected.push_back("action");
  expected.push_back("reward");
  for (int i = 0; i < k; ++i) expected.push_back("n" + std::to_string(i));
  expected.push_back("done");
  if (k == 0 || header != expected) {
    std::string want;
    for (const auto& e : expected) want += (want.empty() ? "" : ",") + e;
    fail(lineno, k == 0 ? "header must start with s0,s1,... (the state columns)" : "header must be " + want);
  }
  out.state_dim = k;
  const std::size_t columns = expected.size();
  while (std::getline(in, line)) {
    ++lineno;
    if (blank(line) || trim(line)[0] == '#') continue;
    const auto cells = split(line);
    if (cells.size() != columns)
      fail(lineno, "expected " + std::to_string(columns) + " columns, got " + std::to_string(cells.size()));
    auto number = [&](std::size_t c) {
      double v = 0;
      const std::string& s = cells[c];
      const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
      if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size())
        fail(lineno, "column " + expected[c] + ": '" + s + "' is not a number");
      if (!std::isfinite(v)) fail(lineno, "column " + expected[c] + ": '" + s + "' is not a finite number");
      return v;
    };
    Transition t;
    t.state.resize(k);
    t.next_state.resize(k);
    for (int i = 0; i < k; ++i) t.state[i] = number(static_cast<std::size_t>(i));
    const std::string& a = cells[static_cast<std::size_t>(k)];
    int action = -1;
    const auto r = std::from_chars(a.data(), a.data() + a.size(), action);
    if (a.empty() || r.ec != std::errc() || r.ptr != a.data() + a.size())
      fail(lineno, "column action: '" + a + "' is not an action index");
    if (action < 0 || action >= actions)
      fail(lineno, "column action: " + a + " is out of range 0.." + std::to_string(actions - 1));
    t.action = action;
    t.reward = number(static_cast<std::size_t>(k) + 1);
    for (int i = 0; i < k; ++i) t.next_state[i] = number(static_cast<std::size_t>(k + 2 + i));
    const std::string& d = cells.back();
    if (d == "1" || d == "true") t.done = true;
    else if (d == "0" || d == "false") t.done = false;
    else fail(lineno, "column done: '" + d + "' must be 0, 1, true or false");
    out.transitions.push_back(std::move(t));
  }
  return clipped_to_state_bounds(std::move(out), file);
}

namespace {

using nlohmann::json;

// The place of a problem in a JSON-lines file.
struct LineAt {
  const std::string& file;
  std::size_t line = 0;
  [[noreturn]] void fail(const std::string& what) const {
    throw DataError(file + ":" + std::to_string(line) + ": " + what);
  }
};

// Lines with a "type" other than "turn" (session headers, events) carry no transition.
bool is_turn(const json& j) { return !j.contains("type") || j["type"] == "turn"; }

// The state `key` of a line; the first state read fixes the size for the whole file.
Eigen::VectorXd state_vector(const json& j, const char* key, int& state_dim, const LineAt& at) {
  if (!j.contains(key)) at.fail(std::string("missing '") + key + "'");
  const json& v = j[key];
  if (!v.is_array()) at.fail(std::string("'") + key + "' must be an array of numbers");
  if (state_dim == 0) state_dim = static_cast<int>(v.size());
  if (static_cast<int>(v.size()) != state_dim || v.empty())
    at.fail(std::string("'") + key + "' has " + std::to_string(v.size()) + " values, expected " +
            std::to_string(state_dim));
  Eigen::VectorXd x(state_dim);
  for (int i = 0; i < state_dim; ++i) {
    const json& e = v[static_cast<std::size_t>(i)];
    if (!e.is_number() || !std::isfinite(e.get<double>()))
      at.fail(std::string("'") + key + "[" + std::to_string(i) + "]' is not a finite number");
    x[i] = e.get<double>();
  }
  return x;
}

constexpr int kRepair = 3;  // the session's forced action; the Q-network has no output for it

// 0..2 for the policy's actions, kRepair for "repair", -1 for anything else.
int action_by_name(const json& name) {
  const auto& known = dialogue_action_names();
  for (std::size_t i = 0; i < known.size(); ++i)
    if (name == known[i]) return static_cast<int>(i);
  return name == "repair" ? kRepair : -1;
}

// The JSON lines of `file` (a torn last line, which a crash leaves, becomes a warning of `out`).
record::JsonLines read_lines(const fs::path& file, Dataset& out) {
  open(file);  // the same errors for a missing file or a directory as the other readers
  try {
    record::JsonLines lines = record::read_json_lines(file);
    if (!lines.torn.empty()) out.warnings.push_back(lines.torn);
    return lines;
  } catch (const record::ReadError& e) {
    throw DataError(e.what());
  }
}

// True when the first turn line names its next state (explicit transitions); a line that is
// not an object leaves the choice to the explicit reader, which reports it.
bool holds_explicit_transitions(const record::JsonLines& lines) {
  for (const auto& line : lines.lines) {
    if (!line.value.is_object()) return true;
    if (is_turn(line.value)) return line.value.contains("next_state");
  }
  return true;
}

// session.json's end_reason, record::kInterrupted when the session never ended (killed).
std::string end_reason_of(const fs::path& meta_file) {
  json meta;
  try {
    meta = record::read_meta(meta_file);
  } catch (const record::ReadError& e) {
    throw DataError(e.what());
  }
  if (meta.contains("end_reason") && !meta["end_reason"].is_null() && !meta["end_reason"].is_string())
    throw DataError(meta_file.string() + ": 'end_reason' must be a string, got " + meta["end_reason"].dump());
  return record::end_reason(meta);
}

// Calls `on_turn(line, at)` for every turn line of `lines` (read from `file`), in order;
// other lines are counted in `out.skipped`.
template <class OnTurn>
void for_each_turn_line(const fs::path& file, const record::JsonLines& lines, Dataset& out, OnTurn&& on_turn) {
  const std::string name = file.string();
  for (const auto& line : lines.lines) {
    const LineAt at{name, line.number};
    if (!line.value.is_object()) at.fail("expected a JSON object");
    if (is_turn(line.value)) on_turn(line.value, at);
    else ++out.skipped;
  }
}

Dataset load_explicit_jsonl(const fs::path& file, const record::JsonLines& lines, Dataset out, int actions) {
  for_each_turn_line(file, lines, out, [&](const json& j, const LineAt& at) {
    if (!j.contains("action")) at.fail("missing 'action'");
    const json& a = j["action"];
    int action = -1;
    if (a.is_number_integer()) {
      action = a.get<int>();
    } else if (a.is_string()) {
      action = action_by_name(a);
      if (action < 0) at.fail("'action' " + a.dump() + " is not an action name");
    } else {
      at.fail("'action' must be an index or a name");
    }
    // A forced repair is the session's choice, not the policy's; there is no Q output for it.
    if (action == kRepair && actions == 3) {
      ++out.skipped;
      return;
    }
    if (action < 0 || action >= actions)
      at.fail("'action' " + a.dump() + " is out of range 0.." + std::to_string(actions - 1));
    Transition t;
    t.state = state_vector(j, "state", out.state_dim, at);
    t.action = action;
    if (!j.contains("reward") || !j["reward"].is_number() || !std::isfinite(j["reward"].get<double>()))
      at.fail("'reward' must be a finite number");
    t.reward = j["reward"].get<double>();
    t.next_state = state_vector(j, "next_state", out.state_dim, at);
    if (!j.contains("done") || !j["done"].is_boolean()) at.fail("'done' must be true or false");
    t.done = j["done"].get<bool>();
    out.transitions.push_back(std::move(t));
  });
  return clipped_to_state_bounds(std::move(out), file);
}

}  // namespace

void Dataset::append(Dataset&& other, const std::string& source) {
  if (other.state_dim != 0 && state_dim != 0 && other.state_dim != state_dim)
    throw DataError(source + ": states have " + std::to_string(other.state_dim) + " values, the data before had " +
                    std::to_string(state_dim));
  if (state_dim == 0) state_dim = other.state_dim;
  transitions.insert(transitions.end(), std::make_move_iterator(other.transitions.begin()),
                     std::make_move_iterator(other.transitions.end()));
  skipped += other.skipped;
  sessions += other.sessions;
  turns += other.turns;
  terminal_sessions += other.terminal_sessions;
  repairs += other.repairs;
  if (clipped == 0) clipped_example = std::move(other.clipped_example);
  clipped += other.clipped;
  for (const auto& [reason, n] : other.end_reasons) end_reasons[reason] += n;
  warnings.insert(warnings.end(), other.warnings.begin(), other.warnings.end());
}

namespace {

Dataset load_session_turns(const fs::path& file, const record::JsonLines& lines, Dataset out, int actions) {
  // A turns.jsonl with its session.json is one session record, ended for a known reason.
  const fs::path meta_file = file.parent_path() / "session.json";
  std::error_code ec;
  const bool record = file.filename() == "turns.jsonl" && fs::is_regular_file(meta_file, ec);
  const std::string end_reason = record ? end_reason_of(meta_file) : "unknown";

  // The turn before the current line, in the same session.
  struct Previous {
    bool valid = false;
    long long turn = 0;
    std::size_t line = 0;
    Eigen::VectorXd state;
    int action = -1;  // -1: no decision at that turn
    std::string action_name;
  } prev;
  bool pair_ends_at_prev = false;  // the newest transition leads into `prev`'s state

  // The last transition is terminal when the session's last line is a turn without a
  // decision: the last answer, at which the policy was told `end` (docs/policy-model-format.md).
  auto close_session = [&] {
    if (!prev.valid) return;
    if (prev.action < 0 && pair_ends_at_prev) {
      out.transitions.back().done = true;
      ++out.terminal_sessions;
    }
    ++out.sessions;
    ++out.end_reasons[end_reason];
    prev = Previous{};
    pair_ends_at_prev = false;
  };

  for_each_turn_line(file, lines, out, [&](const json& j, const LineAt& at) {
    if (j.contains("next_state"))
      at.fail(
          "has 'next_state', but the file's first turn line had none: explicit transitions and "
          "session-record turns cannot be mixed in one file");
    if (!j.contains("turn") || !j["turn"].is_number_integer() || j["turn"].get<long long>() < 0)
      at.fail("'turn' must be the turn's index in its session, an integer >= 0, got " +
              (j.contains("turn") ? j["turn"].dump() : std::string("none")));
    const long long turn = j["turn"].get<long long>();
    if (prev.valid && turn == 0) {
      if (record)
        at.fail("turn 0 again after turn " + std::to_string(prev.turn) + ": a session record (" + meta_file.string() +
                ") holds one session");
      close_session();
    } else if (prev.valid && turn != prev.turn + 1) {
      at.fail("turn " + std::to_string(turn) + " follows turn " + std::to_string(prev.turn) + " (line " +
              std::to_string(prev.line) + "): a turn is missing or the lines are out of order");
    }

    Eigen::VectorXd state = state_vector(j, "state", out.state_dim, at);
    int action = -1;
    std::string action_name;
    if (j.contains("action") && !j["action"].is_null()) {
      const json& a = j["action"];
      const json& named = a.is_object() && a.contains("action") ? a["action"] : a;
      action = named.is_string() ? action_by_name(named) : -1;
      if (action < 0 || (action != kRepair && action >= actions))
        at.fail(
            "'action' must be the decision of the turn, {\"action\": NAME, ...} with NAME summarise, follow_up, "
            "new_episode or repair; got " +
            a.dump());
      action_name = named.get<std::string>();
      if (action == kRepair) ++out.repairs;
    }

    pair_ends_at_prev = false;
    if (prev.valid && prev.action >= 0) {
      // This line's reward is how the coachee answered the previous turn's action.
      if (j.contains("reward_for") && !j["reward_for"].is_null() && j["reward_for"] != prev.action_name)
        at.fail("'reward_for' is " + j["reward_for"].dump() + ", but turn " + std::to_string(prev.turn) + " (line " +
                std::to_string(prev.line) + ") decided \"" + prev.action_name + "\"");
      if (prev.action != kRepair) {
        const json reward = j.value("reward", json());
        if (!reward.is_number() || !std::isfinite(reward.get<double>()))
          at.fail("'reward' must be a finite number, the reward of turn " + std::to_string(prev.turn) + "'s " +
                  prev.action_name + " (line " + std::to_string(prev.line) + "); got " + reward.dump());
        out.transitions.push_back({prev.state, prev.action, reward.get<double>(), state, false});
        pair_ends_at_prev = true;
      }
    }
    ++out.turns;
    prev = Previous{true, turn, at.line, std::move(state), action, std::move(action_name)};
  });
  close_session();
  if (record && out.sessions == 0) {  // a record of a session that ended (or died) before its first turn
    ++out.sessions;
    ++out.end_reasons[end_reason];
  }
  return clipped_to_state_bounds(std::move(out), file);
}

}  // namespace

Dataset load_jsonl(const fs::path& file, int actions) {
  Dataset out;
  const record::JsonLines lines = read_lines(file, out);
  return holds_explicit_transitions(lines) ? load_explicit_jsonl(file, lines, std::move(out), actions)
                                           : load_session_turns(file, lines, std::move(out), actions);
}

Dataset load_session_turns(const fs::path& file, int actions) {
  Dataset out;
  const record::JsonLines lines = read_lines(file, out);  // a missing file is named before its session.json
  return load_session_turns(file, lines, std::move(out), actions);
}

Dataset load_session_record(const fs::path& dir, int actions) {
  std::error_code ec;
  for (const char* part : {"session.json", "turns.jsonl"})
    if (!fs::is_regular_file(dir / part, ec))
      throw DataError(dir.string() + ": not a session record (no " + part +
                      "; a record directory holds session.json "
                      "and turns.jsonl)");
  return load_session_turns(dir / "turns.jsonl", actions);
}

Dataset load_transitions(const fs::path& file, int actions) {
  const std::string ext = file.extension().string();
  if (ext == ".csv") return load_csv(file, actions);
  if (ext == ".jsonl" || ext == ".ndjson") return load_jsonl(file, actions);
  auto in = open(file);
  char c = 0;
  while (in.get(c))
    if (!std::isspace(static_cast<unsigned char>(c))) break;
  return c == '{' ? load_jsonl(file, actions) : load_csv(file, actions);
}

}  // namespace vita::dqn
