// Personas and sentence banks of the simulated coachee (README.md beside this file gives the
// file formats). Loading checks everything and names file, line and key in its errors, so
// a study never runs on a persona that silently lost a value.
#pragma once

#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace vita::sim {

// A normal distribution written as [mean, sd] in the persona file.
struct Normal {
  double mean = 0;
  double sd = 0;
};

// How a persona answers one kind of robot line.
struct Response {
  Normal speech_s;            // speaking time of the answer
  Normal valence;             // facial valence during the answer, relative to resting
  double drift_speech_s = 0;  // added to speech_s.mean per week after the first
  double drift_valence = 0;   // added to valence.mean per week after the first
  double rupture_p = 0;       // chance that the answer shows an interaction rupture
};

struct Persona {
  std::string id;
  std::string description;
  bool pretraining = false;       // stands for the population of the pre-training data
  double words_per_second = 2.3;  // the coachee's speaking rate (sets the answer's length)
  double robot_words_per_second = 2.6;
  double valence_hz = 2;                      // valence samples per simulated second
  double resting_valence = 0.05;              // facial valence while only listening
  double valence_noise = 0.12;                // sd of each valence sample around its mean
  Normal silence_s{2.0, 1.0};                 // pause before the answer starts
  std::map<std::string, Response> responses;  // by line kind; "other" answers any other kind

  // The response to a line of `kind`: its own entry, else "other", else first_question.
  const Response& response(const std::string& kind) const;
};

// Every [persona.<id>] of a personas file, by id.
std::map<std::string, Persona> load_personas(const std::filesystem::path& file);

// What a coachee can say in one exercise: episodes (each a few sentences telling one memory)
// and the reactions that start answers to particular lines.
struct SentenceBank {
  std::vector<std::vector<std::string>> episodes;
  std::map<std::string, std::vector<std::string>> openers;  // by line kind: summarise, repair...
  std::vector<std::string> filler;                          // when an episode has been told
};

// <dir>/<exercise>.toml, with openers and filler from <dir>/common.toml when it exists.
SentenceBank load_sentence_bank(const std::filesystem::path& dir, const std::string& exercise);

// Composes answers of a given length from a bank, keeping track of the episode being told.
class AnswerWriter {
 public:
  explicit AnswerWriter(const SentenceBank& bank) : bank_(&bank) {}
  // An answer of about `words` words to a line of `kind`: first_question and new_episode
  // start an episode not told yet in this session, other kinds go on with the current one.
  std::string answer(const std::string& kind, std::size_t words, std::mt19937_64& rng);

 private:
  const SentenceBank* bank_;
  std::vector<bool> told_;
  int episode_ = -1;
  std::size_t next_sentence_ = 0;
  std::size_t filler_ = 0;
};

std::size_t count_words(const std::string& text);

}  // namespace vita::sim
