// The synthetic data set: the paper's shape, plausible values, reproducible by seed, written
// by `vita rupture-data synth`, and signatures a simple model learns without being perfect.
#include <vita_rupture/folds.hpp>
#include <vita_rupture/near_miss.hpp>
#include <vita_rupture/normalise.hpp>
#include <vita_rupture/synth.hpp>
#include <vita_rupture/windows.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include "rupture_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>
#include <iostream>
#include <numeric>
#include <random>
#include <set>
#include <sstream>

namespace r = vita::rupture;
namespace fs = std::filesystem;
using vita::test::TempDir;
using vita::test::rupture::slurp;

namespace {

std::size_t column(const std::vector<std::string>& names, const std::string& name) {
  return static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin());
}

// A window's summary: per feature its mean, min and max over the window's seconds, and a
// bias term. This is the test's baseline, not part of the library.
Eigen::RowVectorXd summary(const r::Window& w) {
  Eigen::MatrixXd both(w.audio.rows(), 60);
  both << w.audio, w.face;
  Eigen::RowVectorXd s(181);
  s << both.colwise().mean(), both.colwise().minCoeff(), both.colwise().maxCoeff(), 1.0;
  return s;
}

// Class-weighted logistic regression by gradient descent with a little L2.
Eigen::VectorXd fit_logistic(const Eigen::MatrixXd& x, const std::vector<int>& y) {
  const double pos = std::accumulate(y.begin(), y.end(), 0.0), n = static_cast<double>(y.size());
  Eigen::VectorXd w = Eigen::VectorXd::Zero(x.cols()), target(x.rows()), weight(x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    target(i) = y[static_cast<std::size_t>(i)];
    weight(i) = y[static_cast<std::size_t>(i)] ? n / (2 * pos) : n / (2 * (n - pos));
  }
  for (int it = 0; it < 1500; ++it) {
    const Eigen::VectorXd p = (1.0 + (-(x * w).array()).exp()).inverse().matrix();
    const Eigen::VectorXd grad = x.transpose() * ((p - target).cwiseProduct(weight)) / n + 1e-3 * w;
    w -= 0.5 * grad;
  }
  return w;
}

// The area under the ROC curve of `score` for `y` (ties count half).
double auc(const Eigen::VectorXd& score, const std::vector<int>& y) {
  double pairs = 0, wins = 0;
  for (std::size_t i = 0; i < y.size(); ++i)
    for (std::size_t j = 0; j < y.size(); ++j)
      if (y[i] == 1 && y[j] == 0) {
        pairs += 1;
        const double a = score(static_cast<Eigen::Index>(i)), b = score(static_cast<Eigen::Index>(j));
        wins += a > b ? 1.0 : (a == b ? 0.5 : 0.0);
      }
  return wins / pairs;
}

}  // namespace

TEST_CASE("rupture synth: about 100 recordings of 10 minutes, 60 features, rare but present ruptures") {
  const auto recordings = r::synthesize();  // the defaults are the paper's shape
  REQUIRE(recordings.size() == 100);
  std::set<std::string> subjects, ids;
  std::size_t rupture_runs = 0, rupture_seconds = 0;
  const auto& audio = r::audio_names();
  const auto& face = r::face_names();
  for (const auto& rec : recordings) {
    subjects.insert(rec.subject);
    ids.insert(rec.id);
    CHECK(rec.rows() == 600);
    CHECK(rec.audio.cols() == 25);
    CHECK(rec.face.cols() == 35);
    CHECK(rec.time_s.back() >= 599);
    std::size_t runs = 0;
    for (std::size_t i = 0; i < rec.rows(); ++i) {
      rupture_seconds += static_cast<std::size_t>(rec.label[i]);
      if (rec.label[i] && (i == 0 || !rec.label[i - 1])) ++runs;
    }
    CHECK(runs >= 1);
    CHECK(runs <= 8);
    rupture_runs += runs;
    // Plausible ranges: openSMILE's units (formats.md 1.3) and OpenFace's AU scales.
    const auto& a = rec.audio;
    CHECK(a.col(static_cast<Eigen::Index>(column(audio, "Loudness_sma3"))).minCoeff() >= 0);
    CHECK(a.col(static_cast<Eigen::Index>(column(audio, "Loudness_sma3"))).maxCoeff() < 5);
    const auto f0 = a.col(static_cast<Eigen::Index>(column(audio, "F0semitoneFrom27.5Hz_sma3nz")));
    CHECK(f0.minCoeff() >= 0);
    CHECK(f0.maxCoeff() < 60);
    const auto jitter = a.col(static_cast<Eigen::Index>(column(audio, "jitterLocal_sma3nz")));
    CHECK(jitter.minCoeff() >= 0);
    CHECK(jitter.maxCoeff() <= 1);
    const auto shimmer = a.col(static_cast<Eigen::Index>(column(audio, "shimmerLocaldB_sma3nz")));
    CHECK(shimmer.maxCoeff() <= 6.03);
    const auto f1 = a.col(static_cast<Eigen::Index>(column(audio, "F1frequency_sma3nz")));
    CHECK(f1.minCoeff() > 50);
    CHECK(f1.maxCoeff() < 5450);
    CHECK(a.col(static_cast<Eigen::Index>(column(audio, "F3amplitudeLogRelF0_sma3nz"))).minCoeff() >= -201);
    for (std::size_t j = 0; j < 17; ++j) {
      CHECK(rec.face.col(static_cast<Eigen::Index>(j)).minCoeff() >= 0);
      CHECK(rec.face.col(static_cast<Eigen::Index>(j)).maxCoeff() <= 5);
    }
    for (std::size_t j = 17; j < 35; ++j)
      CHECK((rec.face.col(static_cast<Eigen::Index>(j)).array() *
             (1 - rec.face.col(static_cast<Eigen::Index>(j)).array()))
                .abs()
                .maxCoeff() == 0);  // presences 0 or 1
    CHECK(face[17] == "AU01_c");
  }
  CHECK(ids.size() == 100);
  CHECK(subjects.size() >= 20);
  CHECK(subjects.size() <= 40);
  // Ruptures about 3 s long, a few per recording.
  const double mean_length = static_cast<double>(rupture_seconds) / static_cast<double>(rupture_runs);
  CHECK(mean_length > 2);
  CHECK(mean_length < 4.5);

  const auto windows = r::make_windows(recordings);
  CHECK(windows.size() == 100 * 85);
  const auto labels = r::labels_of(windows);
  const double positives = std::accumulate(labels.begin(), labels.end(), 0.0);
  const double share = positives / static_cast<double>(windows.size());
  CHECK(share > 0.01);
  CHECK(share < 0.15);
  std::size_t without_face = 0;
  for (const auto& w : windows) without_face += w.has_face ? 0 : 1;

  // One training fold of the paper's protocol, z-normalised and under-sampled: the tensor the
  // model would see (the paper's was (3602, 10, 25); this set is smaller).
  const auto folds = r::make_folds(r::subjects_of(windows), labels, {5, 1, 1});
  auto normed = windows;
  r::apply_zstats(r::fit_zstats(windows, folds[0].train), normed);
  const auto kept = r::under_sample(normed, folds[0].train);
  std::size_t train_pos = 0;
  for (auto i : folds[0].train) train_pos += static_cast<std::size_t>(labels[i]);
  CHECK(kept.size() == 2 * train_pos);
  std::cout << "rupture synth: " << windows.size() << " windows, " << positives << " positive (" << 100 * share
            << " %), " << without_face << " without a face; fold 1 of 5: " << folds[0].train.size()
            << " training windows, after NearMiss (" << kept.size() << ", " << normed[kept[0]].audio.rows() << ", "
            << normed[kept[0]].audio.cols() << ") audio and (" << kept.size() << ", " << normed[kept[0]].face.rows()
            << ", " << normed[kept[0]].face.cols() << ") face\n";
}

TEST_CASE("rupture synth: the same seed writes the same files, another seed others, and they load") {
  TempDir one, two, three;
  const r::SynthOptions options{9, 4, 1.5, 3, 2};
  CHECK(r::write_synthetic(options, one.path()) == 4);
  CHECK(r::write_synthetic(options, two.path()) == 4);
  r::SynthOptions other = options;
  other.seed = 10;
  r::write_synthetic(other, three.path());
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(one.path()))
    if (e.path().extension() == ".csv") files.push_back(e.path().filename());
  REQUIRE(files.size() == 4);
  for (const auto& f : files) {
    CHECK(slurp(one.path() / f) == slurp(two.path() / f));
    CHECK(slurp(one.path() / f) != slurp(three.path() / f));
  }
  CHECK_THAT(slurp(one.path() / "README.md"), Catch::Contains("synthetic"));
  const auto loaded = r::load_directory(one.path());
  const auto memory = r::synthesize(options);
  REQUIRE(loaded.size() == memory.size());
  for (std::size_t i = 0; i < loaded.size(); ++i) {
    CHECK(loaded[i].id == memory[i].id);
    CHECK(loaded[i].rows() == 180);  // 1.5 min at 2 rows a second
    CHECK(loaded[i].label == memory[i].label);
    CHECK(loaded[i].has_face == memory[i].has_face);
    CHECK(loaded[i].audio.isApprox(memory[i].audio, 1e-5));
  }
  CHECK_THROWS_AS(r::synthesize({1, 0, 10, 25, 1}), std::invalid_argument);
  CHECK_THROWS_AS(r::synthesize({1, 10, 0, 25, 1}), std::invalid_argument);
  CHECK_THROWS_AS(r::synthesize({1, 10, 10, 25, 0}), std::invalid_argument);
}

TEST_CASE("rupture synth: vita rupture-data synth writes the set, bad usage exits 2") {
  TempDir dir;
  const std::string vita = VITA_EXE;
  const auto out = dir / "set";
  const auto ok = vita::test::run_command(vita + " rupture-data synth --out " + out.string() +
                                          " --seed 4 --recordings 3 --minutes 1");
  INFO(ok.out);
  CHECK(ok.status == 0);
  CHECK(r::load_directory(out).size() == 3);
  CHECK_THAT(ok.out, Catch::Contains("synthetic"));
  const auto again = vita::test::run_command(vita + " rupture-data synth --out " + (dir / "again").string() +
                                             " --seed 4 --recordings 3 --minutes 1");
  CHECK(slurp(out / "s01-r1.csv") == slurp(dir / "again" / "s01-r1.csv"));
  CHECK(vita::test::run_command(vita + " rupture-data synth").status == 2);
  CHECK(vita::test::run_command(vita + " rupture-data synth --out x --seed nine").status == 2);
  CHECK(vita::test::run_command(vita + " rupture-data synth --out x --recordings 0").status == 2);
  CHECK(vita::test::run_command(vita + " rupture-data bogus").status == 2);
  const auto no_labels = vita::test::run_command(vita + " rupture-data from-records records --out d");
  CHECK(no_labels.status == 2);
  CHECK_THAT(no_labels.out, Catch::Contains("--labels"));
}

TEST_CASE("rupture synth: its signatures are learnable on held-out subjects, but not trivially") {
  // Another seed and size than the defaults' test above.
  const auto windows = r::make_windows(r::synthesize({77, 60, 10, 20, 1}));
  const auto labels = r::labels_of(windows);
  const auto folds = r::make_folds(r::subjects_of(windows), labels, {4, 1, 5});
  const r::Fold& fold = folds[1];
  auto normed = windows;
  r::apply_zstats(r::fit_zstats(windows, fold.train), normed);
  auto matrix = [&](const std::vector<std::size_t>& idx) {
    Eigen::MatrixXd x(static_cast<Eigen::Index>(idx.size()), 181);
    for (std::size_t i = 0; i < idx.size(); ++i) x.row(static_cast<Eigen::Index>(i)) = summary(normed[idx[i]]);
    return x;
  };
  const Eigen::MatrixXd train_x = matrix(fold.train), test_x = matrix(fold.test);
  std::vector<int> train_y, test_y;
  for (auto i : fold.train) train_y.push_back(labels[i]);
  for (auto i : fold.test) test_y.push_back(labels[i]);
  const double real = auc(test_x * fit_logistic(train_x, train_y), test_y);
  std::vector<int> shuffled = train_y;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937(3));
  const double baseline = auc(test_x * fit_logistic(train_x, shuffled), test_y);
  std::cout << "rupture synth: held-out AUC of a logistic regression on window summaries " << real
            << ", trained on shuffled labels " << baseline << "\n";
  CHECK(real > baseline + 0.15);
  CHECK(real > 0.7);
  CHECK(real < 0.97);
}
