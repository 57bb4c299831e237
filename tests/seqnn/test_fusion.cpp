// Late fusion of the audio and face models' probabilities (the original's rule by default, the
// others selectable), a missing modality, and early fusion's concatenated input.
#include <vita_seqnn/fusion.hpp>

#include <catch2/catch.hpp>

#include <optional>

using namespace vita::seqnn;

TEST_CASE("seqnn late fusion: the original rule takes the min below the pivot and the max from it") {
  const LateFusion rule;  // the default is the original's
  CHECK(rule.rule == LateFusion::Rule::original);
  CHECK(fuse_late(0.3, 0.9, rule) == 0.3);
  CHECK(fuse_late(0.3, 0.1, rule) == 0.1);
  CHECK(fuse_late(0.6, 0.9, rule) == 0.9);
  CHECK(fuse_late(0.6, 0.2, rule) == 0.6);
  CHECK(fuse_late(0.5, 0.2, rule) == 0.5);  // p_audio < 0.5 is the min branch, 0.5 the max
  LateFusion pivot;
  pivot.pivot = 0.7;
  CHECK(fuse_late(0.6, 0.9, pivot) == 0.6);
}

TEST_CASE("seqnn late fusion: mean and min and max by name") {
  CHECK(fuse_late(0.2, 0.6, parse_late_fusion("mean")) == Approx(0.4));
  CHECK(fuse_late(0.2, 0.6, parse_late_fusion("min")) == 0.2);
  CHECK(fuse_late(0.2, 0.6, parse_late_fusion("max")) == 0.6);
  CHECK(fuse_late(0.2, 0.6, parse_late_fusion("original")) == 0.2);
  CHECK(late_fusion_name(parse_late_fusion("mean")) == "mean");
  CHECK_THROWS_WITH(parse_late_fusion("vote"), Catch::Contains("vote") && Catch::Contains("original"));
}

TEST_CASE("seqnn late fusion: a missing modality leaves the other model alone") {
  const LateFusion rule;
  CHECK(fuse_late(std::nullopt, 0.8, rule) == 0.8);
  CHECK(fuse_late(0.3, std::nullopt, rule) == 0.3);
  CHECK_FALSE(fuse_late(std::nullopt, std::nullopt, rule).has_value());
  CHECK(fuse_late(std::optional<double>(0.6), std::optional<double>(0.2), rule) == 0.6);
}

TEST_CASE("seqnn early fusion: audio then face columns, time steps aligned") {
  Sequence audio(3, 2), face(3, 1);
  audio << 1, 2, 3, 4, 5, 6;
  face << 7, 8, 9;
  const Sequence both = early_fusion_input(audio, face);
  REQUIRE(both.rows() == 3);
  REQUIRE(both.cols() == 3);
  CHECK(both(1, 0) == 3);
  CHECK(both(1, 1) == 4);
  CHECK(both(1, 2) == 8);
  CHECK_THROWS_WITH(early_fusion_input(audio, Sequence(4, 1)), Catch::Contains("3 audio") && Catch::Contains("4 face"));
}

TEST_CASE("seqnn early fusion: a missing modality takes the network's mean") {
  Sequence audio(2, 2), face(2, 1);
  audio << 1, 2, 3, 4;
  face << 7, 8;
  Eigen::RowVectorXd mean(3);
  mean << 0.5, -0.5, 9;
  const Sequence no_face = early_fusion_input(audio, true, face, false, mean);
  CHECK(no_face(1, 0) == 3);
  CHECK(no_face(0, 2) == 9);
  CHECK(no_face(1, 2) == 9);
  const Sequence no_audio = early_fusion_input(audio, false, face, true, mean);
  CHECK(no_audio(1, 0) == 0.5);
  CHECK(no_audio(1, 1) == -0.5);
  CHECK(no_audio(1, 2) == 8);
  CHECK_THROWS_WITH(early_fusion_input(audio, true, face, true, Eigen::RowVectorXd(2)),
                    Catch::Contains("a mean of 2 features"));
}
