// Cross-validation folds: subject-independent in every split of every repetition,
// stratified, different across repetitions and the same for the same seed.
#include <vita_rupture/folds.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <iostream>
#include <map>
#include <numeric>
#include <random>
#include <set>

namespace r = vita::rupture;

namespace {

// `subjects` subjects with uneven window counts and positive shares (a seeded draw, not the
// library's generator).
void uneven(int subjects, unsigned seed, std::vector<std::string>& ids, std::vector<int>& labels) {
  std::mt19937 gen(seed);
  for (int s = 0; s < subjects; ++s) {
    const int n = 20 + static_cast<int>(gen() % 150);
    const double share = (gen() % 4 == 0) ? 0.0 : 0.02 + 0.2 * (gen() % 1000) / 1000.0;
    for (int i = 0; i < n; ++i) {
      ids.push_back("subj" + std::to_string(s));
      labels.push_back((gen() % 10000) / 10000.0 < share ? 1 : 0);
    }
  }
}

double share(const std::vector<std::size_t>& idx, const std::vector<int>& labels) {
  double pos = 0;
  for (auto i : idx) pos += labels[i];
  return pos / static_cast<double>(idx.size());
}

}  // namespace

TEST_CASE("rupture folds: 5 x 10 splits, every subject on one side of each, every sample tested once a repeat") {
  for (unsigned seed : {1u, 2u, 3u}) {
    std::vector<std::string> ids;
    std::vector<int> labels;
    uneven(23, seed, ids, labels);
    const auto folds = r::make_folds(ids, labels, {5, 10, seed});
    REQUIRE(folds.size() == 50);
    for (int rep = 0; rep < 10; ++rep) {
      std::vector<int> tested(ids.size(), 0);
      for (int f = 0; f < 5; ++f) {
        const r::Fold& fold = folds[static_cast<std::size_t>(rep * 5 + f)];
        CHECK(fold.repeat == rep);
        CHECK(fold.fold == f);
        CHECK(fold.train.size() + fold.test.size() == ids.size());
        CHECK(std::is_sorted(fold.train.begin(), fold.train.end()));
        CHECK(std::is_sorted(fold.test.begin(), fold.test.end()));
        std::set<std::string> train_subjects, test_subjects;
        for (auto i : fold.train) train_subjects.insert(ids[i]);
        for (auto i : fold.test) test_subjects.insert(ids[i]), ++tested[i];
        for (const auto& s : test_subjects) CHECK(train_subjects.count(s) == 0);
        CHECK(!fold.test.empty());
      }
      CHECK(std::all_of(tested.begin(), tested.end(), [](int n) { return n == 1; }));
    }
  }
}

TEST_CASE("rupture folds: each fold's positive share stays close to the whole set's") {
  std::vector<std::string> ids;
  std::vector<int> labels;
  uneven(30, 7, ids, labels);
  std::vector<std::size_t> all(ids.size());
  std::iota(all.begin(), all.end(), 0);
  const double whole = share(all, labels);
  REQUIRE(whole > 0.02);
  const auto folds = r::make_folds(ids, labels, {5, 10, 11});
  double worst = 0, worst_size = 0;
  for (const auto& fold : folds) {
    worst = std::max(worst, std::abs(share(fold.test, labels) - whole) / whole);
    worst_size = std::max(worst_size, std::abs(static_cast<double>(fold.test.size()) / ids.size() - 0.2) / 0.2);
  }
  INFO("worst relative error of a fold's positive share " << worst << ", of its size " << worst_size);
  CHECK(worst < 0.25);
  CHECK(worst_size < 0.25);
  // Against folds of whole subjects dealt in turn, with no eye on the labels: clearly better.
  std::map<std::string, int> fold_of;
  double naive = 0;
  for (std::size_t i = 0; i < ids.size(); ++i) fold_of.emplace(ids[i], static_cast<int>(fold_of.size()) % 5);
  for (int f = 0; f < 5; ++f) {
    std::vector<std::size_t> test;
    for (std::size_t i = 0; i < ids.size(); ++i)
      if (fold_of[ids[i]] == f) test.push_back(i);
    naive = std::max(naive, std::abs(share(test, labels) - whole) / whole);
  }
  INFO("dealt in turn: " << naive);
  std::cout << "rupture folds: positive share " << whole << "; worst fold of 50 off by " << 100 * worst
            << " % of it (subjects dealt in turn: " << 100 * naive << " %), worst fold size off by " << 100 * worst_size
            << " %\n";
  CHECK(worst < naive);
}

TEST_CASE("rupture folds: the same seed gives the same folds, repeats and seeds differ") {
  std::vector<std::string> ids;
  std::vector<int> labels;
  uneven(12, 5, ids, labels);
  const auto a = r::make_folds(ids, labels, {5, 3, 42});
  const auto b = r::make_folds(ids, labels, {5, 3, 42});
  const auto c = r::make_folds(ids, labels, {5, 3, 43});
  for (std::size_t i = 0; i < a.size(); ++i) CHECK(a[i].test == b[i].test);
  bool repeats_differ = false, seeds_differ = false;
  for (int f = 0; f < 5; ++f) {
    repeats_differ |= a[static_cast<std::size_t>(f)].test != a[static_cast<std::size_t>(5 + f)].test;
    seeds_differ |= a[static_cast<std::size_t>(f)].test != c[static_cast<std::size_t>(f)].test;
  }
  CHECK(repeats_differ);
  CHECK(seeds_differ);
  CHECK_THROWS_WITH(r::make_folds({"a", "a", "b"}, {0, 1, 0}, {5, 1, 1}), Catch::Contains("subjects"));
  CHECK_THROWS_AS(r::make_folds({"a", "b"}, {0}, {2, 1, 1}), std::invalid_argument);
  CHECK_THROWS_AS(r::make_folds({"a", "b"}, {0, 1}, {1, 1, 1}), std::invalid_argument);
}
