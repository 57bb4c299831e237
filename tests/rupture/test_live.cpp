// LiveWindows: a stream of per-second vectors, pushed as they would come live, is cut into the
// same windows make_windows cuts the whole recording into: the same starts, values and
// missing modalities, across gaps and missing faces.
#include <vita_rupture/live.hpp>
#include <vita_rupture/synth.hpp>

#include <catch2/catch.hpp>

#include <random>

namespace r = vita::rupture;

namespace {

// Pushes a recording's rows in time order, the audio and face of a row as two vectors (the
// face a little later, as another node's message would be), and collects the windows.
std::vector<r::Window> live(const r::Recording& rec, const r::WindowOptions& options) {
  r::LiveWindows stream(options, 2.0, rec.subject, rec.id);
  std::vector<r::Window> out;
  auto take = [&](std::vector<r::Window> ws) {
    for (auto& w : ws) out.push_back(std::move(w));
  };
  for (std::size_t i = 0; i < rec.rows(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    if (rec.has_audio[i]) take(stream.push_audio(rec.time_s[i], rec.audio.row(row)));
    if (rec.has_face[i]) take(stream.push_face(rec.time_s[i] + 0.01, rec.face.row(row)));
  }
  take(stream.finish());
  CHECK(stream.late() == 0);
  return out;
}

void check_same(const std::vector<r::Window>& live_windows, const std::vector<r::Window>& batch) {
  REQUIRE(live_windows.size() == batch.size());
  for (std::size_t i = 0; i < batch.size(); ++i) {
    INFO("window " << i << " at " << batch[i].start_s);
    CHECK(live_windows[i].start_s == batch[i].start_s);
    CHECK(live_windows[i].has_audio == batch[i].has_audio);
    CHECK(live_windows[i].has_face == batch[i].has_face);
    CHECK(live_windows[i].audio.isApprox(batch[i].audio, 1e-12));
    CHECK(live_windows[i].face.isApprox(batch[i].face, 1e-12));
    CHECK(live_windows[i].recording == batch[i].recording);
  }
}

// Without the labels (a live stream has none), so that make_windows' labels do not differ.
r::Recording unlabelled(r::Recording rec) {
  std::fill(rec.label.begin(), rec.label.end(), 0);
  return rec;
}

}  // namespace

TEST_CASE("rupture live windows: the synthetic set's recordings give make_windows' windows", "[rupture][live]") {
  // Another seed and size than the synth tests; some of these recordings lose the face.
  const auto recordings = r::synthesize({31, 6, 3, 3, 1});
  std::size_t windows = 0, without_face = 0;
  for (const auto& rec : recordings) {
    for (const r::WindowOptions options : {r::WindowOptions{}, r::WindowOptions{8, 0, 1}, r::WindowOptions{5, 4, 1}}) {
      INFO(rec.id << ", length " << options.length_s << " overlap " << options.overlap_s);
      const auto batch = r::make_windows(r::resample(unlabelled(rec)), options);
      check_same(live(rec, options), batch);
      windows += batch.size();
      for (const auto& w : batch) without_face += w.has_face ? 0 : 1;
    }
  }
  CHECK(windows > 100);
  CHECK(without_face > 0);
}

TEST_CASE("rupture live windows: gaps, a late camera and a modality that stops", "[rupture][live]") {
  // Hand-made: seconds 0-24 with audio, face from 3 s, nothing in 25-27 (a gap), then audio
  // alone from 28 to 49; two rows in some seconds, at uneven times.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  r::Recording rec;
  rec.id = "hand";
  rec.subject = "h1";
  std::vector<std::pair<double, int>> rows;  // time, modality (0 audio, 1 face)
  for (int s = 0; s < 50; ++s) {
    if (s >= 25 && s < 28) continue;
    rows.push_back({s + 0.9 * u(rng), 0});
    if (s % 7 == 0) rows.push_back({s + 0.95, 0});
    if (s >= 3 && s < 25) rows.push_back({s + 0.5 * u(rng), 1});
  }
  std::sort(rows.begin(), rows.end());
  rec.audio = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows.size()), 25);
  rec.face = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows.size()), 35);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    rec.time_s.push_back(rows[i].first);
    const bool audio = rows[i].second == 0;
    rec.has_audio.push_back(audio ? 1 : 0);
    rec.has_face.push_back(audio ? 0 : 1);
    rec.label.push_back(0);
    (audio ? rec.audio : rec.face).row(row).setRandom();
  }
  const auto batch = r::make_windows(r::resample(rec), {});
  // [0,10), [7,17), [14,24), then after the gap [28,38), [35,45).
  REQUIRE(batch.size() == 5);
  CHECK(batch[3].start_s == 28);
  CHECK_FALSE(batch[3].has_face);
  r::LiveWindows stream({}, 2.0, "h1", "hand");
  std::vector<r::Window> got;
  for (std::size_t i = 0; i < rec.rows(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    auto ws = rec.has_audio[i] ? stream.push_audio(rec.time_s[i], rec.audio.row(row))
                               : stream.push_face(rec.time_s[i], rec.face.row(row));
    // A window is cut once its seconds are over, not before: after the camera stops, within
    // grace_s of the audio passing its end.
    for (const auto& w : ws) CHECK(rec.time_s[i] >= w.start_s + 10);
    for (const auto& w : ws) CHECK(rec.time_s[i] < w.start_s + 10 + 2.0 + 1.0);
    for (auto& w : ws) got.push_back(std::move(w));
  }
  for (auto& w : stream.finish()) got.push_back(std::move(w));
  check_same(got, batch);

  // Vectors of the wrong size, and a time that goes back, are refused.
  CHECK_THROWS_WITH(stream.push_audio(60, Eigen::RowVectorXd::Zero(24)), Catch::Contains("24 values, expected 25"));
  CHECK_THROWS_WITH(stream.push_audio(10, Eigen::RowVectorXd::Zero(25)), Catch::Contains("time goes back"));
}

TEST_CASE("rupture live windows: a vector for a window already cut is dropped and counted", "[rupture][live]") {
  r::LiveWindows stream({}, 0.5);
  std::vector<r::Window> got;
  for (int s = 0; s < 12; ++s)
    for (auto& w : stream.push_audio(s + 0.5, Eigen::RowVectorXd::Constant(25, s))) got.push_back(w);
  REQUIRE(got.size() == 1);  // [0, 10), cut without a face after the grace
  CHECK_FALSE(got[0].has_face);
  CHECK(got[0].audio(9, 0) == 9);
  // The camera's second 4 comes after that window was cut: too late for it; second 8 still
  // belongs to the next window [7, 17).
  stream.push_face(4.2, Eigen::RowVectorXd::Zero(35));
  CHECK(stream.late() == 1);
  stream.push_face(8.2, Eigen::RowVectorXd::Zero(35));
  CHECK(stream.late() == 1);
}
