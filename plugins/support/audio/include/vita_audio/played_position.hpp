// Where a chunk of the robot's played audio goes on a listener's sample clock (the microphone's,
// or a simulated room's): the one rule that utility.echo_canceller, which lines the played audio
// up with what the microphone heard, and sensor.simulated_microphone, which plays it back into
// its room, share, so that the room and the canceller agree on where each sample was played.
//
// A played chunk ends with the sample just played (actuator.speaker's `played`), so its stamp
// says where it ends. The chunks of one line follow on from each other as a loudspeaker plays
// them, so a chunk whose stamp puts it a little before the previous one's end (a late tick: the
// stamp is when the speaker got to it, after it had been played) goes on at that end, without a
// click or an overlap. It never follows on when its stamp puts it later than that end by more
// than the stamp's own jitter: the speaker paused (a sentence still being synthesised, the gap
// between two lines), and following on would place the rest of the line earlier than it was
// played, by as much as every such pause added up. A listener that then takes its samples for
// ones already heard loses them; a room plays them early.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace vita::audio {

struct PlayedPlacement {
  // A chunk whose stamp puts it up to this before the previous one's end follows on.
  std::int64_t early_frames = 0;
  // Or up to this after it (the stamp's jitter: about a millisecond of the speaker's clock).
  std::int64_t late_frames = 0;
};

// The listener's sample at which a played chunk of `frames` samples starts, given the sample
// its stamp says it ends at and where the previous chunk of the same source ended (none for a
// source's first chunk, or after the line changed).
inline std::int64_t place_played(std::int64_t stamp_end, std::int64_t frames, std::optional<std::int64_t> previous_end,
                                 const PlayedPlacement& placement) {
  const std::int64_t at = stamp_end - frames;
  if (previous_end && at > *previous_end - placement.early_frames && at <= *previous_end + placement.late_frames)
    return *previous_end;
  return at;
}

// The placement for audio at `rate` Hz: 20 ms early, 2 ms late.
inline PlayedPlacement played_placement(int rate) { return {rate / 50, rate / 500}; }

// One source's played audio placed chunk by chunk: the rule above, with the end of the chunk
// before and the line it belonged to (a chunk of another line has no chunk before it).
class PlayedPlacer {
 public:
  explicit PlayedPlacer(int rate = 16000) : rule_(played_placement(rate)) {}

  // Where the chunk of `frames` samples of `line`, whose stamp says it ends at `stamp_end`, starts.
  std::int64_t place(std::int64_t stamp_end, std::int64_t frames, const std::string& line) {
    if (line != line_) end_.reset();
    line_ = line;
    const std::int64_t at = place_played(stamp_end, frames, end_, rule_);
    end_ = at + frames;
    return at;
  }
  // Where the last chunk placed ended (none before the first).
  std::optional<std::int64_t> end() const { return end_; }
  // The last chunk went elsewhere after all (a room cannot play into its past): it ended at `end`.
  void moved(std::int64_t end) { end_ = end; }

 private:
  PlayedPlacement rule_;
  std::optional<std::int64_t> end_;
  std::string line_;
};

}  // namespace vita::audio
