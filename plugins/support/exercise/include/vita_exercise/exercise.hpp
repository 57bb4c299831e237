// Exercise files (configs/exercises/<id>.toml, format in docs/session-protocol.md), read into
// a checked struct. Every language back-end needs the same texts (the LLM's system context,
// the scripted lines, the robot's expression per kind of line) and must say the scripted
// lines the same way, so the loader is a support library, `vita_exercise`
// (plugins/support/exercise), that any plugin can link:
//
//   vita_add_plugin(NAME language.mine SOURCES mine.cpp LIBRARIES vita_exercise)
//   #include <vita_exercise/exercise.hpp>
#pragma once

#include <array>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vita::exercise {

// The kinds of line a session says; every exercise gives an emotion and gesture for each.
inline constexpr std::array<std::string_view, 11> kLineKinds = {
    "greeting",    "introduction", "explanation", "first_question", "summarise", "follow_up",
    "new_episode", "repair",       "closing",     "stop",           "safe"};

// The kinds a language back-end's `generate` writes (its request's `action`): the policy's
// decided actions, and the exercise's single scripted lines, which the session tree asks for
// by name. Every back-end serves all of them (docs/session-protocol.md).
inline constexpr std::array<std::string_view, 4> kDecidedKinds = {"summarise", "follow_up", "new_episode", "repair"};
inline constexpr std::array<std::string_view, 4> kScriptedKinds = {"introduction", "explanation", "first_question",
                                                                   "closing"};
bool is_scripted_kind(std::string_view kind);
// Both lists, decided first: what a language plugin's contract says `generate` accepts.
std::vector<std::string> generated_kinds();

// The exercise ids in the order of the four weekly sessions.
inline constexpr std::array<std::string_view, 4> kStandardOrder = {"savouring", "gratitude", "accomplishment",
                                                                   "optimism"};

struct Expression {
  std::string emotion;
  std::string gesture;
};

struct Exercise {
  std::filesystem::path file;  // where it was read from
  std::string id;
  std::string name;
  std::string description;   // the LLM's system context
  std::string introduction;  // week 1 only
  std::string explanation;
  std::string first_question;
  std::vector<std::string> new_episode;
  std::vector<std::string> repair;
  std::string closing;
  std::map<std::string, Expression, std::less<>> expression;  // one per kLineKinds entry

  // The expression for `kind`; throws std::out_of_range naming the kind when there is none.
  const Expression& expression_for(std::string_view kind) const;
  // The scripted text of a single-line kind (introduction, explanation, first_question,
  // closing); throws std::out_of_range for any other kind.
  const std::string& scripted(std::string_view kind) const;
};

// A bad exercise file. what() reads "<file>:<line>:<column>: <key>: <problem>" (without the
// position when the key is missing), so the researcher can go straight to the mistake.
class ExerciseError : public std::runtime_error {
 public:
  ExerciseError(std::filesystem::path file, std::string key, const std::string& what)
      : std::runtime_error(what), file_(std::move(file)), key_(std::move(key)) {}
  const std::filesystem::path& file() const { return file_; }
  const std::string& key() const { return key_; }  // dotted, e.g. "expression.repair.gesture"

 private:
  std::filesystem::path file_;
  std::string key_;
};

// Parses TOML text; `file` names it in errors and is stored in Exercise::file.
Exercise parse_exercise(std::string_view toml_text, const std::filesystem::path& file);
// Reads and parses one file. The file's stem must equal its `id`.
Exercise load_exercise(const std::filesystem::path& file);
// `<dir>/<id>.toml`; an unknown id is an ExerciseError listing the ids that exist.
Exercise load_exercise(const std::filesystem::path& dir, std::string_view id);
using Exercises = std::map<std::string, Exercise, std::less<>>;

// Every `*.toml` in `dir`, by id; a directory without any is an error.
Exercises load_exercises(const std::filesystem::path& dir);
// The ids of the `*.toml` files in `dir`, sorted (nothing is parsed).
std::vector<std::string> exercise_ids(const std::filesystem::path& dir);

// Fills `{name}` and `{next_exercise}`. An empty value also removes the comma or space
// before the placeholder, so "Well done, {name}." reads "Well done." without a name.
std::string fill_placeholders(std::string_view text, std::string_view name, std::string_view next_exercise);

// What `{next_exercise}` says after exercise `id`: the name of `requested` (an exercise id;
// said as given when `all` has no such exercise), or without a request the name of the next
// exercise of kStandardOrder; "" after the last or for an exercise outside that order.
std::string next_exercise_name(const Exercises& all, std::string_view id, std::string_view requested);

}  // namespace vita::exercise
