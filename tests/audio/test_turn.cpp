// The end-of-turn tracker fed voice-activity events directly: thresholds, the mid-sentence
// rule, the silence before an answer, and what is dropped.
#include <vita_audio/turn.hpp>

#include <catch2/catch.hpp>

using vita::audio::ends_mid_sentence;
using vita::audio::TurnOptions;
using vita::audio::TurnTracker;

TEST_CASE("mid-sentence endings are recognised, complete ones are not", "[audio][turn]") {
  CHECK(ends_mid_sentence("I went to the market and"));
  CHECK(ends_mid_sentence("I went to the market because"));
  CHECK(ends_mid_sentence("It was with my"));
  CHECK(ends_mid_sentence("Well, first of all,"));
  CHECK(ends_mid_sentence("I felt um"));
  CHECK(ends_mid_sentence("AND "));
  CHECK_FALSE(ends_mid_sentence("I went to the market."));
  CHECK_FALSE(ends_mid_sentence("i went to the market"));  // unpunctuated recogniser output
  CHECK_FALSE(ends_mid_sentence("Was it the end?"));
  CHECK_FALSE(ends_mid_sentence("I'm proud of it!"));
  CHECK_FALSE(ends_mid_sentence(""));
  CHECK_FALSE(ends_mid_sentence("   "));
}

TEST_CASE("a turn ends once, after the threshold of silence, with speech and silence measured", "[audio][turn]") {
  TurnTracker t(TurnOptions{1.0, 2.0, 0.25});
  t.robot_done(0.5);
  CHECK_FALSE(t.advance(1.0));
  t.speech_start(2.0);
  t.speech_end(3.0, 1.0);
  CHECK_FALSE(t.advance(3.5));  // a pause inside the answer
  t.speech_start(3.7);
  t.speech_end(5.2, 1.5);
  CHECK_FALSE(t.advance(6.1));
  const auto turn = t.advance(6.2);
  REQUIRE(turn);
  CHECK(turn->speech_s == Approx(2.5));
  CHECK(turn->silence_s == Approx(1.5));  // robot done at 0.5, first onset at 2.0
  CHECK(turn->segments == 2);
  CHECK(turn->start_s == 2.0);
  CHECK(turn->end_s == 5.2);
  CHECK(turn->ended_at_s == 6.2);
  CHECK_FALSE(t.advance(7.0));  // once
  CHECK_FALSE(t.advance(100.0));
  // The next answer's silence counts from the end of this turn when the robot says nothing.
  t.speech_start(9.2);
  t.speech_end(10.0, 0.8);
  const auto next = t.advance(11.0);
  REQUIRE(next);
  CHECK(next->silence_s == Approx(3.0));
}

TEST_CASE("a transcript in mid-sentence makes the turn wait for the longer threshold", "[audio][turn]") {
  TurnTracker t(TurnOptions{1.0, 2.0, 0.25});
  t.speech_start(1.0);
  t.speech_end(2.0, 1.0);
  t.transcript("I went to the market because");
  CHECK_FALSE(t.advance(3.5));  // 1.5 s of silence: enough normally, not here
  t.speech_start(3.6);
  t.speech_end(4.5, 0.9);
  t.transcript("it was sunny.");
  const auto turn = t.advance(5.5);
  REQUIRE(turn);
  CHECK(turn->text == "I went to the market because it was sunny.");
  CHECK_FALSE(turn->mid_sentence);
  CHECK(turn->speech_s == Approx(1.9));

  // Still in mid-sentence after the longer threshold: the turn ends anyway.
  t.speech_start(8.0);
  t.speech_end(9.0, 1.0);
  t.transcript("and then");
  CHECK_FALSE(t.advance(10.9));
  const auto late = t.advance(11.0);
  REQUIRE(late);
  CHECK(late->mid_sentence);
}

TEST_CASE("a blip shorter than the minimum speech is not a turn", "[audio][turn]") {
  TurnTracker t(TurnOptions{1.0, 2.0, 0.25});
  t.robot_done(1.0);
  t.speech_start(2.0);
  t.speech_end(2.1, 0.1);  // a cough
  CHECK_FALSE(t.advance(4.0));
  CHECK_FALSE(t.turn_open());
  t.speech_start(5.0);
  t.speech_end(6.0, 1.0);
  const auto turn = t.advance(7.0);
  REQUIRE(turn);
  CHECK(turn->silence_s == Approx(4.0));  // still from the robot's line, the cough is ignored
}

TEST_CASE("the end of the stream ends an open turn, even mid-speech", "[audio][turn]") {
  TurnTracker t;
  t.speech_start(1.0);
  const auto turn = t.finish(2.5);
  REQUIRE(turn);
  CHECK(turn->speech_s == Approx(1.5));
  CHECK(turn->at_end_of_stream);
  CHECK_FALSE(t.finish(3.0));
}

TEST_CASE("with a recogniser, the turn waits for the final transcript of its last segment", "[audio][turn]") {
  TurnOptions opt{1.0, 2.0, 0.25};
  opt.await_transcript = true;
  TurnTracker t(opt);
  t.speech_start(1.0);
  t.speech_end(2.0, 1.0);
  CHECK_FALSE(t.waiting_for_transcript(2.5));  // the silence is not long enough yet
  CHECK(t.transcript_pending());
  CHECK_FALSE(t.advance(3.5));
  CHECK(t.waiting_for_transcript(3.5));
  t.transcript("i went to the market", 2.0);
  CHECK_FALSE(t.transcript_pending());
  const auto turn = t.advance(3.5);
  REQUIRE(turn);
  CHECK(turn->text == "i went to the market");
  CHECK_FALSE(turn->mid_sentence);
}

TEST_CASE("a final transcript in mid-sentence after the wait still gets the longer threshold", "[audio][turn]") {
  TurnOptions opt{1.0, 2.0, 0.25};
  opt.await_transcript = true;
  TurnTracker t(opt);
  t.speech_start(1.0);
  t.speech_end(2.0, 1.0);
  CHECK_FALSE(t.advance(3.2));
  t.transcript("i went to the market and", 2.0);
  CHECK_FALSE(t.advance(3.2));  // 1.2 s: the sentence goes on
  const auto turn = t.advance(4.0);
  REQUIRE(turn);
  CHECK(turn->mid_sentence);
}

TEST_CASE("a transcript of a segment that ended before the turn began is dropped", "[audio][turn]") {
  TurnOptions opt{1.0, 2.0, 0.25};
  opt.await_transcript = true;
  TurnTracker t(opt);
  t.speech_start(1.0);
  t.speech_end(2.0, 1.0);
  t.stop_waiting();  // the recogniser was too slow
  REQUIRE(t.advance(3.0));
  t.transcript("late words", 2.0);  // after the turn: not the next turn's
  t.speech_start(5.0);
  t.transcript("still late", 2.0);
  t.speech_end(6.0, 1.0);
  t.transcript("the new answer", 6.0);
  const auto turn = t.advance(7.0);
  REQUIRE(turn);
  CHECK(turn->text == "the new answer");
}

TEST_CASE("without the final, a partial transcript in mid-sentence extends the silence", "[audio][turn]") {
  TurnTracker t(TurnOptions{1.0, 2.0, 0.25});
  t.speech_start(1.0);
  t.partial("i was thinking about my");
  t.speech_end(2.0, 1.0);
  CHECK_FALSE(t.advance(3.5));
  const auto turn = t.advance(4.0);
  REQUIRE(turn);
  CHECK(turn->mid_sentence);
  // The final replaces the partial: a complete sentence ends at the ordinary threshold.
  t.speech_start(5.0);
  t.partial("i was thinking about my");
  t.speech_end(6.0, 1.0);
  t.transcript("i was thinking about my mother", 6.0);
  REQUIRE(t.advance(7.0));
}
