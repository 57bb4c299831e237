// The wording language.template builds its lines from. Kept apart from the logic so the
// lines can be read (and reviewed) as a whole.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace vita_template {

using Lines = std::vector<std::string>;

// Acknowledgements by the valence of what the coachee said.
const Lines& acknowledgements(const std::string& valence, bool strong);

// Summary frames; "{clause}" is the coachee's clause turned to the second person.
const Lines& summary_frames();
// An optional sentence after a summary that ties it to the exercise ("{clause}" unused).
const Lines& summary_ties(const std::string& exercise);
// When there is nothing to summarise.
const Lines& empty_summaries();

// Follow-up questions by slot type: person, place, activity, feeling_positive,
// feeling_negative (placeholders {person}, {place}, {place_at}, {activity}, {feeling}),
// and "generic" when nothing was found. The exercise's own questions come first in the pool;
// an unknown exercise gets the shared ones only.
Lines follow_ups(const std::string& exercise, const std::string& slot);

}  // namespace vita_template
