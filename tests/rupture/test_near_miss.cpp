// NearMiss against imbalanced-learn's selections (formats.md section 5.3, sets A and B), on
// sets of our own whose neighbours and scores are worked out below by hand, and against
// imbalanced-learn itself on random sets.
#include <vita_rupture/near_miss.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <random>
#include <sstream>
#include <vector>

namespace r = vita::rupture;
using Indices = std::vector<std::size_t>;

namespace {

struct Set {
  Eigen::MatrixXd x;
  std::vector<int> y;
};

Set make(const std::vector<std::pair<double, double>>& points, const std::vector<int>& labels) {
  Set s;
  s.x.resize(static_cast<Eigen::Index>(points.size()), 2);
  for (std::size_t i = 0; i < points.size(); ++i)
    s.x.row(static_cast<Eigen::Index>(i)) << points[i].first, points[i].second;
  s.y = labels;
  return s;
}

Set set_a() {
  std::vector<std::pair<double, double>> p;
  for (int k = 0; k < 8; ++k) p.push_back({k, 0});
  p.insert(p.end(), {{0.5, 1}, {1.5, 1}, {6.5, 3}});
  return make(p, {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1});
}

Set set_b() {
  std::vector<std::pair<double, double>> p;
  for (int k = 0; k < 10; ++k) p.push_back({k, 0});
  p.insert(p.end(), {{0, 2}, {1, 2}, {2, 2}, {9, 5}});
  return make(p, {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1});
}

Indices run(const Set& s, int version, int k = 3, int k3 = 3) { return r::near_miss(s.x, s.y, {version, k, k3}); }

}  // namespace

TEST_CASE("near miss: imbalanced-learn's selections on formats.md's set A") {
  const Set a = set_a();
  CHECK(run(a, 1) == Indices{2, 1, 3, 8, 9, 10});
  CHECK(run(a, 2) == Indices{2, 1, 3, 8, 9, 10});
  CHECK(run(a, 3) == Indices{7, 6, 5, 8, 9, 10});
  CHECK(r::near_miss(a.x, a.y) == Indices{2, 1, 3, 8, 9, 10});  // version 1 is the default
}

TEST_CASE("near miss: imbalanced-learn's selections on formats.md's set B, ties to the lower index") {
  const Set b = set_b();
  CHECK(run(b, 1) == Indices{1, 0, 2, 3, 10, 11, 12, 13});
  CHECK(run(b, 2) == Indices{2, 1, 3, 4, 10, 11, 12, 13});
  CHECK(run(b, 3) == Indices{9, 8, 7, 3, 10, 11, 12, 13});
}

TEST_CASE("near miss: a hand-made set with known neighbours, labels in another order") {
  // Majority label 5 on a line at x = 0, 1, 2, 3, 10 (indices 0, 2, 3, 5, 6); minority label 2
  // at x = 1.5 and 9 (indices 1 and 4), all at y = 0. The minority comes first in label order.
  const Set s = make({{0, 0}, {1.5, 0}, {1, 0}, {2, 0}, {9, 0}, {3, 0}, {10, 0}}, {5, 2, 5, 5, 2, 5, 5});
  // k = 1: a majority point's distance to its nearest minority point:
  //   idx0 1.5, idx2 0.5, idx3 0.5, idx5 1.5, idx6 1 -> v1 keeps 2 and 3 (a tie, lower first).
  CHECK(run(s, 1, 1) == Indices{1, 4, 2, 3});
  // v2, k = 1: the farthest minority point: idx0 9, idx2 8, idx3 7, idx5 6, idx6 8.5 -> 5, 3.
  CHECK(run(s, 2, 1) == Indices{1, 4, 5, 3});
  // k = 2 (both minority points): sums idx0 10.5, idx2 8.5, idx3 7.5, idx5 7.5, idx6 9.5:
  // v1 and v2 agree, 3 before 5 on the tie.
  CHECK(run(s, 1, 2) == Indices{1, 4, 3, 5});
  CHECK(run(s, 2, 2) == Indices{1, 4, 3, 5});
  // v3, k3 = 1: the majority point nearest each minority point: 1.5 -> idx2 (x=1, tied with
  // idx3 at x=2: the lower index), 9 -> idx6; candidates {2, 6}; with k = 1 their scores
  // 0.5 and 1: the largest first.
  CHECK(run(s, 3, 1, 1) == Indices{1, 4, 6, 2});
  // k3 = 2: 1.5 -> idx2, idx3; 9 -> idx6, idx5; candidates {2, 3, 5, 6}, k = 1 scores
  // 0.5, 0.5, 1.5, 1 -> 5, 6.
  CHECK(run(s, 3, 1, 2) == Indices{1, 4, 5, 6});
}

TEST_CASE("near miss: three classes, each but the minority cut to its size, and refusals") {
  // Class 0: 4 points near the origin, class 1: 1 point, class 2: 3 points.
  const Set s = make({{0, 0}, {1, 0}, {5, 5}, {0, 1}, {4, 4}, {9, 9}, {3, 3}, {2, 0}}, {0, 0, 1, 0, 2, 2, 2, 0});
  // Distances to the minority (5,5): class 0: idx0 7.07, idx1 6.40, idx3 6.40, idx7 5.83 ->
  // idx7; class 2: idx4 1.41, idx5 5.66, idx6 2.83 -> idx4.
  CHECK(run(s, 1, 1) == Indices{7, 2, 4});
  CHECK_THROWS_WITH(run(s, 1, 2), Catch::Contains("n_neighbors"));  // 2 > 1 minority sample
  CHECK_THROWS_WITH(run(s, 4), Catch::Contains("version"));
  CHECK_THROWS_WITH(run(s, 1, 0), Catch::Contains("n_neighbors"));
  const Set one = make({{0, 0}, {1, 1}}, {3, 3});
  CHECK_THROWS_WITH(run(one, 1, 1), Catch::Contains("class"));
  CHECK_THROWS_AS(r::near_miss(Eigen::MatrixXd::Zero(3, 2), {0, 1}), std::invalid_argument);
}

TEST_CASE("near miss: windows are flattened step by step, audio then face, and selected by index") {
  std::vector<r::Window> windows;
  for (int i = 0; i < 8; ++i) {
    r::Window w;
    w.audio = Eigen::MatrixXd::Constant(3, 25, i);
    w.face = Eigen::MatrixXd::Constant(3, 35, -i);
    w.audio(1, 2) = 100 + i;
    w.face(2, 0) = 200 + i;
    w.label = (i == 2 || i == 6) ? 1 : 0;
    windows.push_back(w);
  }
  const Eigen::MatrixXd flat = r::flatten(windows, {5, 1}, r::Inputs::both);
  REQUIRE(flat.rows() == 2);
  REQUIRE(flat.cols() == 3 * 60);
  CHECK(flat(0, 60 + 2) == 105);    // step 1, audio feature 2
  CHECK(flat(0, 120 + 25) == 205);  // step 2, face feature 0
  CHECK(flat(1, 0) == 1);
  CHECK(r::flatten(windows, {0}, r::Inputs::face).cols() == 105);
  CHECK(r::flatten(windows, {0}, r::Inputs::audio)(0, 25 + 2) == 100);
  // Training windows 1..7 only: minority 2 and 6; each majority window's nearest two.
  const std::vector<std::size_t> train = {1, 2, 3, 4, 5, 6, 7};
  const auto kept = r::under_sample(windows, train, {1, 1, 3});
  // Distances grow with |i - j|, so the windows next to 2 and 6 are the nearest: 1, 3, 5, 7 at
  // distance "1 step"; the first two of them by index.
  CHECK(kept == Indices{1, 3, 2, 6});
  for (auto k : kept) CHECK(k != 0);  // never a window outside the training set
}

TEST_CASE("near miss: the same selections as imbalanced-learn itself on random sets") {
  // Sets the test draws (sizes, dimensions, class balance, k), run through Debian's
  // python3-imblearn 0.10 (tests/rupture/near_miss_reference.py) and through near_miss.
  vita::test::TempDir dir;
  std::mt19937 gen(20261224);
  auto pick = [&](int lo, int hi) { return lo + static_cast<int>(gen() % static_cast<unsigned>(hi - lo + 1)); };
  std::normal_distribution<double> normal;
  struct Trial {
    Set set;
    int version, k, k3;
  };
  std::vector<Trial> trials;
  std::string files;
  for (int t = 0; t < 30; ++t) {
    Trial trial{{}, 1 + t % 3, 0, 0};
    const int minority = pick(3, 12), majority = minority + pick(1, 40), dims = pick(1, 12);
    const int third = t % 4 == 3 ? pick(minority + 1, minority + 10) : 0;  // sometimes three classes
    trial.k = pick(1, std::min(minority, 4));
    trial.k3 = pick(1, 4);
    auto& y = trial.set.y;
    for (int i = 0; i < minority; ++i) y.push_back(1);
    for (int i = 0; i < majority; ++i) y.push_back(0);
    for (int i = 0; i < third; ++i) y.push_back(2);
    std::shuffle(y.begin(), y.end(), gen);
    auto& x = trial.set.x;
    x.resize(static_cast<Eigen::Index>(y.size()), dims);
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      for (Eigen::Index j = 0; j < dims; ++j) x(i, j) = normal(gen) + (y[static_cast<std::size_t>(i)] == 1 ? 0.7 : 0.0);
    std::ostringstream text;
    text.precision(17);
    text << trial.version << " " << trial.k << " " << trial.k3 << "\n";
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      text << y[static_cast<std::size_t>(i)];
      for (Eigen::Index j = 0; j < dims; ++j) text << " " << x(i, j);
      text << "\n";
    }
    files += " " + dir.write("set" + std::to_string(t) + ".txt", text.str()).string();
    trials.push_back(std::move(trial));
  }
  const auto ref = vita::test::run_command("/usr/bin/python3 " + std::string(VITA_SOURCE_DIR) +
                                           "/tests/rupture/near_miss_reference.py" + files);
  INFO(ref.out);
  REQUIRE(ref.status == 0);
  std::istringstream lines(ref.out);
  std::size_t compared = 0;
  for (std::string line; std::getline(lines, line) && compared < trials.size(); ++compared) {
    const Trial& t = trials[compared];
    Indices expected;
    std::istringstream in(line);
    for (std::size_t v; in >> v;) expected.push_back(v);
    INFO("set " << compared << ": version " << t.version << ", k " << t.k << ", k3 " << t.k3);
    CHECK(run(t.set, t.version, t.k, t.k3) == expected);
  }
  CHECK(compared == trials.size());
}
