#include <vita_exercise/exercise.hpp>

#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include <algorithm>
#include <cctype>
#include <functional>
#include <set>

namespace vita::exercise {
namespace {

namespace fs = std::filesystem;

constexpr std::array<std::string_view, 7> kTextKeys = {"id",          "name",           "description", "introduction",
                                                       "explanation", "first_question", "closing"};
constexpr std::array<std::string_view, 2> kListKeys = {"new_episode", "repair"};

using vita::toml_read::type_name;

// Thrown as a toml_read::ValueError; exercise_from makes it an ExerciseError naming the key.
[[noreturn]] void fail_at(const fs::path& file, const toml::node& n, const std::string& key,
                          const std::string& problem) {
  vita::toml_read::fail(file.string(), &n, key, problem);
}

[[noreturn]] void fail_missing(const fs::path& file, const std::string& key, const std::string& what) {
  throw ExerciseError(file, key, file.string() + ": missing key '" + key + "' (" + what + ")");
}

std::string joined(auto const& items) {
  std::string s;
  for (const auto& i : items) s += (s.empty() ? "" : ", ") + std::string(i);
  return s;
}

bool blank(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isspace(c); });
}

// Only the placeholders the protocol defines; a typo such as {nmae} would otherwise be
// said aloud by the robot.
void check_placeholders(const fs::path& file, const toml::node& n, const std::string& key, std::string_view text) {
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '}') fail_at(file, n, key, "'}' without a matching '{'");
    if (text[i] != '{') continue;
    const auto close = text.find('}', i);
    if (close == std::string_view::npos) fail_at(file, n, key, "'{' without a matching '}'");
    const auto name = text.substr(i + 1, close - i - 1);
    if (name != "name" && name != "next_exercise")
      fail_at(file, n, key, "unknown placeholder {" + std::string(name) + "} (allowed: {name}, {next_exercise})");
    i = close;
  }
}

std::string read_text(const fs::path& file, const toml::table& t, std::string_view key, const std::string& prefix,
                      const std::string& what) {
  const std::string full = prefix + std::string(key);
  const toml::node* n = t.get(key);
  if (!n) fail_missing(file, full, what);
  const std::string& s = vita::toml_read::expect_string(file.string(), *n, full);
  if (blank(s)) fail_at(file, *n, full, "must not be empty");
  check_placeholders(file, *n, full, s);
  return s;
}

std::vector<std::string> read_list(const fs::path& file, const toml::table& t, std::string_view key,
                                   const std::string& what) {
  const std::string k(key);
  const toml::node* n = t.get(key);
  if (!n) fail_missing(file, k, what);
  const auto* a = n->as_array();
  if (!a) fail_at(file, *n, k, "expected an array of strings, got " + std::string(type_name(*n)));
  if (a->empty()) fail_at(file, *n, k, "needs at least one line");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const toml::node& item = *a->get(i);
    const std::string ik = k + "[" + std::to_string(i) + "]";
    const std::string& s = vita::toml_read::expect_string(file.string(), item, ik);
    if (blank(s)) fail_at(file, item, ik, "must not be empty");
    check_placeholders(file, item, ik, s);
    out.push_back(s);
  }
  return out;
}

const char* text_doc(std::string_view key) {
  if (key == "id") return "the exercise id, equal to the file name";
  if (key == "name") return "the exercise's display name";
  if (key == "description") return "what the exercise is and how the coach behaves";
  if (key == "introduction") return "week 1: what positive psychology is and how the sessions work";
  if (key == "explanation") return "how this week's exercise works";
  if (key == "first_question") return "the question asking for the first episode";
  if (key == "closing") return "thanks, and a reminder of next week's session";
  return "";
}

}  // namespace

bool is_scripted_kind(std::string_view kind) {
  return std::find(kScriptedKinds.begin(), kScriptedKinds.end(), kind) != kScriptedKinds.end();
}

std::vector<std::string> generated_kinds() {
  std::vector<std::string> out(kDecidedKinds.begin(), kDecidedKinds.end());
  out.insert(out.end(), kScriptedKinds.begin(), kScriptedKinds.end());
  return out;
}

const Expression& Exercise::expression_for(std::string_view kind) const {
  auto it = expression.find(kind);
  if (it == expression.end())
    throw std::out_of_range("exercise '" + id + "' has no expression for '" + std::string(kind) + "'");
  return it->second;
}

const std::string& Exercise::scripted(std::string_view kind) const {
  if (kind == "introduction") return introduction;
  if (kind == "explanation") return explanation;
  if (kind == "first_question") return first_question;
  if (kind == "closing") return closing;
  throw std::out_of_range("'" + std::string(kind) + "' is not a single scripted line of an exercise");
}

namespace {

Exercise read_exercise(const fs::path& file, const toml::table& doc) {
  Exercise ex;
  ex.file = file;
  ex.id = read_text(file, doc, "id", "", text_doc("id"));
  ex.name = read_text(file, doc, "name", "", text_doc("name"));
  ex.description = read_text(file, doc, "description", "", text_doc("description"));
  ex.introduction = read_text(file, doc, "introduction", "", text_doc("introduction"));
  ex.explanation = read_text(file, doc, "explanation", "", text_doc("explanation"));
  ex.first_question = read_text(file, doc, "first_question", "", text_doc("first_question"));
  ex.closing = read_text(file, doc, "closing", "", text_doc("closing"));
  ex.new_episode = read_list(file, doc, "new_episode", "prompts asking for another episode");
  ex.repair = read_list(file, doc, "repair", "apologies after an interaction rupture");

  std::set<std::string, std::less<>> known(kTextKeys.begin(), kTextKeys.end());
  known.insert(kListKeys.begin(), kListKeys.end());
  known.insert("expression");
  // After the known keys, so a mistyped value is reported before a stray key.
  for (const auto& [k, v] : doc) {
    if (!known.count(k.str())) fail_at(file, v, std::string(k.str()), "unknown key (known: " + joined(known) + ")");
  }

  const toml::node* en = doc.get("expression");
  if (!en) fail_missing(file, "expression", "a table [expression.<kind>] per kind of line: " + joined(kLineKinds));
  const toml::table& et = vita::toml_read::expect_table(file.string(), *en, "expression");
  for (const auto& [k, v] : et) {
    const auto kind = k.str();
    if (std::find(kLineKinds.begin(), kLineKinds.end(), kind) == kLineKinds.end())
      fail_at(file, v, "expression." + std::string(kind), "unknown kind of line (kinds: " + joined(kLineKinds) + ")");
  }
  for (const auto kind : kLineKinds) {
    const std::string key = "expression." + std::string(kind);
    const toml::node* kn = et.get(kind);
    if (!kn) fail_missing(file, key, "the emotion and gesture for " + std::string(kind) + " lines");
    const auto* kt = kn->as_table();
    if (!kt) fail_at(file, *kn, key, "expected a table with emotion and gesture, got " + std::string(type_name(*kn)));
    for (const auto& [f, fv] : *kt) {
      if (f.str() != "emotion" && f.str() != "gesture")
        fail_at(file, fv, key + "." + std::string(f.str()), "unknown key (known: emotion, gesture)");
    }
    Expression e;
    e.emotion = read_text(file, *kt, "emotion", key + ".", "the robot's emotion, e.g. \"happy\"");
    e.gesture = read_text(file, *kt, "gesture", key + ".", "the robot's gesture, e.g. \"nod\"");
    ex.expression.emplace(std::string(kind), std::move(e));
  }
  return ex;
}

// `read` parses the file within the limits of every TOML file; its errors, and the values
// read_exercise refuses, become ExerciseErrors.
Exercise exercise_from(const fs::path& file, const std::function<toml::table()>& read) {
  toml::table doc;
  try {
    doc = read();
  } catch (const vita::toml_read::Error& e) {
    throw ExerciseError(file, "", e.what());
  }
  try {
    return read_exercise(file, doc);
  } catch (const vita::toml_read::ValueError& e) {
    throw ExerciseError(file, e.place.key, e.what());
  }
}

}  // namespace

Exercise parse_exercise(std::string_view toml_text, const fs::path& file) {
  return exercise_from(file, [&] { return vita::toml_read::parse_text(toml_text, file.string()); });
}

Exercise load_exercise(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw ExerciseError(file, "", file.string() + ": exercise file not found");
  Exercise ex = exercise_from(file, [&] { return vita::toml_read::parse_file(file, "exercise file"); });
  if (ex.id != file.stem().string()) {
    throw ExerciseError(file, "id",
                        file.string() + ": id: \"" + ex.id +
                            "\" differs from the file name; the exercise is looked up as \"" + file.stem().string() +
                            "\"");
  }
  return ex;
}

std::vector<std::string> exercise_ids(const fs::path& dir) {
  std::vector<std::string> ids;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() == ".toml" && it->is_regular_file(ec)) ids.push_back(it->path().stem().string());
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

Exercise load_exercise(const fs::path& dir, std::string_view id) {
  const fs::path file = dir / (std::string(id) + ".toml");
  std::error_code ec;
  const bool safe_id = !id.empty() && id.find('/') == std::string_view::npos && id.find("..") == std::string_view::npos;
  if (!safe_id || !fs::is_regular_file(file, ec)) {
    const auto ids = exercise_ids(dir);
    throw ExerciseError(file, "",
                        "unknown exercise '" + std::string(id) + "': no " + file.string() + " (exercises in " +
                            dir.string() + ": " + (ids.empty() ? std::string("none") : joined(ids)) + ")");
  }
  return load_exercise(file);
}

Exercises load_exercises(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw ExerciseError(dir, "", dir.string() + ": exercises directory not found");
  Exercises out;
  for (const auto& id : exercise_ids(dir)) {
    Exercise ex = load_exercise(dir / (id + ".toml"));
    out.emplace(ex.id, std::move(ex));
  }
  if (out.empty()) throw ExerciseError(dir, "", dir.string() + ": no exercise files (*.toml) in the directory");
  return out;
}

std::string fill_placeholders(std::string_view text, std::string_view name, std::string_view next_exercise) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '{') {
      const auto close = text.find('}', i);
      if (close != std::string_view::npos) {
        const auto key = text.substr(i + 1, close - i - 1);
        if (key == "name" || key == "next_exercise") {
          const auto value = key == "name" ? name : next_exercise;
          if (value.empty()) {
            while (!out.empty() && out.back() == ' ') out.pop_back();
            if (!out.empty() && out.back() == ',') out.pop_back();
          } else {
            out += value;
          }
          i = close;
          continue;
        }
      }
    }
    out += text[i];
  }
  return out;
}

std::string next_exercise_name(const Exercises& all, std::string_view id, std::string_view requested) {
  if (!requested.empty()) {
    auto it = all.find(requested);
    return it == all.end() ? std::string(requested) : it->second.name;
  }
  auto pos = std::find(kStandardOrder.begin(), kStandardOrder.end(), id);
  if (pos == kStandardOrder.end() || pos + 1 == kStandardOrder.end()) return "";
  auto it = all.find(*(pos + 1));
  return it == all.end() ? "" : it->second.name;
}

}  // namespace vita::exercise
