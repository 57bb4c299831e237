// The parts of an exercise file (configs/exercises/<id>.toml, docs/session-protocol.md) the
// OpenAI language back-end uses: the description as system context, the scripted lines for
// repair and fallbacks, and the expression of each kind of line.
#pragma once

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::openai {

struct Expression {
  std::string emotion;
  std::string gesture;
};

struct Exercise {
  std::filesystem::path file;
  std::string id;
  std::string name;
  std::string description;
  std::string first_question;
  std::vector<std::string> new_episode;
  std::vector<std::string> repair;
  std::map<std::string, Expression> expression;  // by kind of line
};

// Throws std::runtime_error naming the file and the key for anything malformed.
Exercise load_exercise(const std::filesystem::path& file);

// Every *.toml in dir, by id. Throws when the directory is missing, a file is malformed, an
// id differs from its file name, or the directory holds no exercise.
std::map<std::string, Exercise> load_exercises(const std::filesystem::path& dir);

}  // namespace vita::openai
