#include "phrases.hpp"

namespace vita_template {

const Lines& acknowledgements(const std::string& valence, bool strong) {
  static const Lines very_good = {"That sounds wonderful!", "How lovely!", "Oh, that's wonderful to hear.",
                                  "What a lovely thing to share.", "That sounds really special."};
  static const Lines good = {"That sounds nice.", "I'm glad to hear that.", "That's lovely.", "How nice.",
                             "That sounds really good."};
  static const Lines neutral = {"I see.", "Thank you for sharing that.", "Okay, thank you.", "Thanks for telling me.",
                                "I see, thank you."};
  static const Lines bad = {"That sounds hard.", "I'm sorry to hear that.", "That must have been difficult.",
                            "That sounds tough.", "Thank you for telling me, that can't have been easy."};
  if (valence == "positive") return strong ? very_good : good;
  if (valence == "negative") return bad;
  return neutral;
}

const Lines& summary_frames() {
  static const Lines f = {"So {clause}.",
                          "It sounds like {clause}.",
                          "If I understood you well, {clause}.",
                          "What I'm hearing is that {clause}.",
                          "Let me see if I got that right: {clause}.",
                          "You're telling me that {clause}.",
                          "In other words, {clause}.",
                          "So, to sum up, {clause}."};
  return f;
}

const Lines& summary_ties(const std::string& exercise) {
  static const std::map<std::string, Lines> ties = {
      {"savouring", {"That sounds like a moment worth savouring.", "It's good to stay with that memory for a moment."}},
      {"gratitude", {"That's something to be grateful for.", "It's good to notice things like that."}},
      {"accomplishment", {"That's a real accomplishment.", "You can be proud of that."}},
      {"optimism", {"That's worth keeping in mind.", "Thank you for sharing how that turned out."}},
  };
  static const Lines none;
  auto it = ties.find(exercise);
  return it == ties.end() ? none : it->second;
}

const Lines& empty_summaries() {
  static const Lines e = {"It sounds like that meant something to you.", "Thank you, I can tell that matters to you.",
                          "I hear you. Thank you for sharing that with me."};
  return e;
}

namespace {

const std::map<std::string, Lines>& shared_questions() {
  static const std::map<std::string, Lines> q = {
      {"person",
       {"What was it like to share that with {person}?", "What does {person} mean to you?",
        "How did {person} make that moment special?", "What did {person} say or do that stayed with you?"}},
      {"place",
       {"What do you remember most about {place}?", "What was it like {place_at}?",
        "What did you notice around you {place_at}?", "What makes {place} a good place for you?"}},
      {"activity",
       {"What do you enjoy most about {activity}?", "How did you feel while {activity}?",
        "What was the best moment of {activity}?", "How did you get into {activity}?"}},
      {"feeling_positive",
       {"What made you feel so {feeling}?", "When did you first notice feeling {feeling}?",
        "What helps you feel {feeling} like that?"}},
      {"feeling_negative",
       {"What helped you when you felt {feeling}?",
        "Was there anything, even something small, that helped when you felt {feeling}?",
        "Is that {feeling} feeling still with you now?"}},
      {"generic",
       {"What made that stand out for you?", "Can you tell me a little more about it?",
        "How did you feel in that moment?", "What do you take away from it?"}},
  };
  return q;
}

const std::map<std::string, std::map<std::string, Lines>>& exercise_questions() {
  static const std::map<std::string, std::map<std::string, Lines>> q = {
      {"savouring",
       {{"person",
         {"What was the best part of being with {person}?",
          "If you picture that moment with {person} again, what do you see?"}},
        {"place",
         {"If you close your eyes and imagine {place} again, what do you notice?",
          "What did you see and hear {place_at}?"}},
        {"activity",
         {"Which part of {activity} would you like to live again?",
          "What would you like to remember about {activity}?"}},
        {"feeling_positive",
         {"Can you bring back that {feeling} feeling for a moment? What is it like?",
          "How long did that {feeling} feeling stay with you?"}},
        {"feeling_negative", {"Even while you felt {feeling}, was there a good moment, even a small one?"}},
        {"generic",
         {"What made that moment feel so good?", "If you could live one part of it again, which part would it be?",
          "What did you see, hear or feel in that moment?"}}}},
      {"gratitude",
       {{"person",
         {"What would you like to say to {person} to thank them?", "What do you appreciate most about {person}?"}},
        {"place", {"What about {place} are you most thankful for?", "Who or what made the time {place_at} possible?"}},
        {"activity", {"Who made {activity} possible for you?", "What about {activity} are you most grateful for?"}},
        {"feeling_positive", {"How did feeling {feeling} change the rest of your day?"}},
        {"feeling_negative", {"Even when you felt {feeling}, was there something or someone you felt thankful for?"}},
        {"generic",
         {"Why does that mean so much to you?", "Who helped to make that happen?",
          "How did it feel to receive that?"}}}},
      {"accomplishment",
       {{"person", {"How did {person} react when they heard about it?", "Did {person} help you get there?"}},
        {"place", {"What was it like to get that done {place_at}?"}},
        {"activity",
         {"What did it take from you to manage {activity}?", "Which of your strengths helped you with {activity}?"}},
        {"feeling_positive", {"What did you do that made you feel {feeling}?"}},
        {"feeling_negative", {"You kept going while you felt {feeling}. What helped you do that?"}},
        {"generic",
         {"What strengths helped you to do that?", "How did you feel when you had done it?",
          "What was the hardest part, and how did you get through it?"}}}},
      {"optimism",
       {{"person",
         {"How did {person} help you see a new way forward?", "What part did {person} play in the door that opened?"}},
        {"place", {"What new door opened for you {place_at}?"}},
        {"activity",
         {"How did {activity} open a new door for you?",
          "What did {activity} make possible that wasn't there before?"}},
        {"feeling_positive", {"What helped you feel {feeling} about what came next?"}},
        {"feeling_negative", {"How did you get from feeling {feeling} to seeing a new chance?"}},
        {"generic",
         {"What new door opened for you after that?", "What did you learn from it?",
          "Looking back, what good came out of it?"}}}},
  };
  return q;
}

}  // namespace

Lines follow_ups(const std::string& exercise, const std::string& slot) {
  Lines out;
  if (auto e = exercise_questions().find(exercise); e != exercise_questions().end()) {
    if (auto s = e->second.find(slot); s != e->second.end()) out = s->second;
  }
  if (auto s = shared_questions().find(slot); s != shared_questions().end())
    out.insert(out.end(), s->second.begin(), s->second.end());
  return out;
}

}  // namespace vita_template
