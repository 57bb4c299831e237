#include <vita_openai/exercise.hpp>

#include <toml++/toml.h>

#include <sstream>

namespace vita::openai {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& file, const std::string& key, const std::string& problem,
                       const toml::source_region* where = nullptr) {
  std::ostringstream s;
  s << file.string();
  if (where && where->begin.line) s << ":" << where->begin.line << ":" << where->begin.column;
  s << ": " << key << ": " << problem;
  throw std::runtime_error(s.str());
}

std::string text(const toml::table& t, const fs::path& file, const char* key, bool required) {
  const toml::node* n = t.get(key);
  if (!n) {
    if (required) fail(file, key, "missing (a string is required)");
    return {};
  }
  if (!n->is_string()) fail(file, key, "expected a string", &n->source());
  return n->as_string()->get();
}

// A list of lines; a single string is accepted as a list of one.
std::vector<std::string> lines(const toml::table& t, const fs::path& file, const char* key) {
  const toml::node* n = t.get(key);
  if (!n) return {};
  if (n->is_string()) return {n->as_string()->get()};
  const toml::array* a = n->as_array();
  if (!a) fail(file, key, "expected an array of strings", &n->source());
  std::vector<std::string> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const toml::node& e = *a->get(i);
    if (!e.is_string()) fail(file, std::string(key) + "[" + std::to_string(i) + "]", "expected a string", &e.source());
    if (!e.as_string()->get().empty()) out.push_back(e.as_string()->get());
  }
  return out;
}

}  // namespace

Exercise load_exercise(const fs::path& file) {
  toml::table doc;
  try {
    doc = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    fail(file, "(syntax)", std::string(e.description()), &e.source());
  }
  Exercise ex;
  ex.file = file;
  ex.id = text(doc, file, "id", true);
  if (ex.id != file.stem().string())
    fail(file, "id", "\"" + ex.id + "\" differs from the file name (expected \"" + file.stem().string() + "\")",
         &doc.get("id")->source());
  ex.name = text(doc, file, "name", false);
  ex.description = text(doc, file, "description", true);
  ex.first_question = text(doc, file, "first_question", false);
  ex.new_episode = lines(doc, file, "new_episode");
  ex.repair = lines(doc, file, "repair");
  if (ex.repair.empty()) fail(file, "repair", "missing or empty (the repair action needs at least one line)");
  if (const toml::node* e = doc.get("expression")) {
    const toml::table* kinds = e->as_table();
    if (!kinds) fail(file, "expression", "expected a table of kinds", &e->source());
    for (const auto& [kind, value] : *kinds) {
      const std::string k(kind.str());
      const toml::table* t = value.as_table();
      if (!t) fail(file, "expression." + k, "expected a table {emotion, gesture}", &value.source());
      Expression x;
      x.emotion = text(*t, file, "emotion", false);
      x.gesture = text(*t, file, "gesture", false);
      ex.expression[k] = x;
    }
  }
  return ex;
}

std::map<std::string, Exercise> load_exercises(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error("exercises_dir " + dir.string() + " is not a directory");
  std::map<std::string, Exercise> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml" || !entry.is_regular_file()) continue;
    Exercise ex = load_exercise(entry.path());
    out.emplace(ex.id, std::move(ex));
  }
  if (out.empty()) throw std::runtime_error("exercises_dir " + dir.string() + " holds no <id>.toml exercise file");
  return out;
}

}  // namespace vita::openai
