#include <vita/dqn/transitions.hpp>

#include <vita/dqn/model_file.hpp>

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
    cells.push_back(trim(std::string_view(line).substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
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
  while (static_cast<std::size_t>(k) < header.size() && header[static_cast<std::size_t>(k)] == "s" + std::to_string(k)) ++k;
  std::vector<std::string> expected;
  for (int i = 0; i < k; ++i) expected.push_back("s" + std::to_string(i));
  expected.push_back("action");
  expected.push_back("reward");
  for (int i = 0; i < k; ++i) expected.push_back("n" + std::to_string(i));
  expected.push_back("done");
  if (k == 0 || header != expected) {
    std::string want;
    for (const auto& e : expected) want += (want.empty() ? "" : ",") + e;
    fail(lineno, k == 0 ? "header must start with s0,s1,... (the state columns)"
                        : "header must be " + want);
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
    if (d == "1" || d == "true")
      t.done = true;
    else if (d == "0" || d == "false")
      t.done = false;
    else
      fail(lineno, "column done: '" + d + "' must be 0, 1, true or false");
    out.transitions.push_back(std::move(t));
  }
  return out;
}

Dataset load_jsonl(const fs::path& file, int actions) {
  using nlohmann::json;
  auto in = open(file);
  Dataset out;
  const std::string name = file.string();
  auto fail = [&](std::size_t line, const std::string& what) -> void {
    throw DataError(name + ":" + std::to_string(line) + ": " + what);
  };
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (blank(line)) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception& e) {
      fail(lineno, std::string("not valid JSON: ") + e.what());
    }
    if (!j.is_object()) fail(lineno, "expected a JSON object");
    if (j.contains("type") && j["type"] != "turn") {
      ++out.skipped;
      continue;
    }
    auto vec = [&](const char* key) {
      if (!j.contains(key)) fail(lineno, std::string("missing '") + key + "'");
      const json& v = j[key];
      if (!v.is_array()) fail(lineno, std::string("'") + key + "' must be an array of numbers");
      if (out.state_dim == 0) out.state_dim = static_cast<int>(v.size());
      if (static_cast<int>(v.size()) != out.state_dim || v.empty())
        fail(lineno, std::string("'") + key + "' has " + std::to_string(v.size()) + " values, expected " +
                         std::to_string(out.state_dim));
      Eigen::VectorXd x(out.state_dim);
      for (int i = 0; i < out.state_dim; ++i) {
        const json& e = v[static_cast<std::size_t>(i)];
        if (!e.is_number() || !std::isfinite(e.get<double>()))
          fail(lineno, std::string("'") + key + "[" + std::to_string(i) + "]' is not a finite number");
        x[i] = e.get<double>();
      }
      return x;
    };
    if (!j.contains("action")) fail(lineno, "missing 'action'");
    const json& a = j["action"];
    int action = -1;
    if (a.is_number_integer()) {
      action = a.get<int>();
    } else if (a.is_string()) {
      const auto& known = dialogue_action_names();
      for (std::size_t i = 0; i < known.size(); ++i)
        if (a == known[i]) action = static_cast<int>(i);
      if (a == "repair") action = 3;
      if (action < 0) fail(lineno, "'action' " + a.dump() + " is not an action name");
    } else {
      fail(lineno, "'action' must be an index or a name");
    }
    // A forced repair is the session's choice, not the policy's; there is no Q output for it.
    if (action == 3 && actions == 3) {
      ++out.skipped;
      continue;
    }
    if (action < 0 || action >= actions)
      fail(lineno, "'action' " + a.dump() + " is out of range 0.." + std::to_string(actions - 1));
    Transition t;
    t.state = vec("state");
    t.action = action;
    if (!j.contains("reward") || !j["reward"].is_number() || !std::isfinite(j["reward"].get<double>()))
      fail(lineno, "'reward' must be a finite number");
    t.reward = j["reward"].get<double>();
    t.next_state = vec("next_state");
    if (!j.contains("done") || !j["done"].is_boolean()) fail(lineno, "'done' must be true or false");
    t.done = j["done"].get<bool>();
    out.transitions.push_back(std::move(t));
  }
  return out;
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
