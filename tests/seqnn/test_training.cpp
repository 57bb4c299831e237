// fit(): it learns a temporal pattern (held-out accuracy), class weights move predictions on an
// imbalanced set, early stopping restores the best epoch's weights, and a seed reproduces a run.
#include "seqnn_support.hpp"

#include <vita_seqnn/network.hpp>
#include <vita_seqnn/train.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace vita::seqnn;
using seqnn_test::arch;

namespace {

struct Dataset {
  std::vector<Sequence> x;
  std::vector<int> y;
};

double normal(Rng& rng) {  // Box-Muller
  const double u1 = 1.0 - rng.uniform(), u2 = rng.uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// Noise in 4 features over 10 steps, with a pulse in feature 0 and one in feature 1 at random
// times. Label 1: feature 0's pulse comes first; label 0: feature 1's does. Every sequence has
// both pulses, so only their order tells the classes apart (no per-feature average does).
Dataset order_task(int n, std::uint64_t seed) {
  Rng rng(seed);
  Dataset d;
  for (int i = 0; i < n; ++i) {
    Sequence s(10, 4);
    for (Eigen::Index k = 0; k < s.size(); ++k) s.data()[k] = 0.5 * normal(rng);
    const int label = static_cast<int>(rng.below(2));
    const int first = static_cast<int>(rng.below(5));
    const int second = first + 2 + static_cast<int>(rng.below(static_cast<std::size_t>(8 - first - 1)));
    s(first, label == 1 ? 0 : 1) += 2.0;
    s(second, label == 1 ? 1 : 0) += 2.0;
    d.x.push_back(s);
    d.y.push_back(label);
  }
  return d;
}

double accuracy(const Network& net, const Dataset& d) {
  const Eigen::VectorXd p = net.predict(d.x);
  int right = 0;
  for (std::size_t i = 0; i < d.y.size(); ++i) right += (p(static_cast<Eigen::Index>(i)) >= 0.5) == (d.y[i] == 1);
  return static_cast<double>(right) / static_cast<double>(d.y.size());
}

}  // namespace

TEST_CASE("seqnn fit: LSTM and GRU and BiLSTM learn which pulse comes first (held-out test set)") {
  const Dataset train = order_task(600, 1001), test = order_task(300, 2002);
  for (const std::string model : {"lstm", "gru", "bilstm"}) {
    Network net(arch(model, 4, 16, 1), 3);
    FitOptions options;
    options.max_epochs = 40;
    options.learning_rate = 0.01;
    options.seed = 5;
    int calls = 0;
    options.on_epoch = [&](const EpochReport& r) {
      ++calls;
      CHECK(r.epoch == calls);
      CHECK(r.max_epochs == 40);
      return true;
    };
    const History h = fit(net, train.x, train.y, options);
    INFO(model << ": best epoch " << h.best_epoch << " of " << h.train_loss.size());
    CHECK(calls == static_cast<int>(h.train_loss.size()));
    CHECK(h.validation_loss.size() == h.train_loss.size());
    CHECK(h.train_loss.back() < h.train_loss.front());
    CHECK(accuracy(net, test) > 0.85);
  }
}

TEST_CASE("seqnn fit: balanced class weights raise the predictions on an imbalanced set") {
  // 10% positives, weakly told apart by the mean of feature 0.
  Rng rng(77);
  std::vector<Sequence> x;
  std::vector<int> y;
  for (int i = 0; i < 400; ++i) {
    const int label = i % 10 == 0 ? 1 : 0;
    Sequence s(6, 2);
    for (Eigen::Index k = 0; k < s.size(); ++k) s.data()[k] = normal(rng);
    s.col(0).array() += label ? 0.4 : 0.0;
    x.push_back(s);
    y.push_back(label);
  }
  FitOptions options;
  options.max_epochs = 15;
  options.learning_rate = 0.01;
  options.validation_fraction = 0;
  Network plain(arch("gru", 2, 8, 1), 4);
  fit(plain, x, y, options);
  const auto weights = balanced_class_weights(y);
  CHECK(weights[0] == Approx(400.0 / (2 * 360)));
  CHECK(weights[1] == Approx(400.0 / (2 * 40)));
  options.class_weights = weights;
  Network weighted(arch("gru", 2, 8, 1), 4);
  fit(weighted, x, y, options);
  const double mean_plain = plain.predict(x).mean(), mean_weighted = weighted.predict(x).mean();
  INFO("mean p unweighted " << mean_plain << ", balanced " << mean_weighted);
  CHECK(mean_plain < 0.25);
  CHECK(mean_weighted > mean_plain + 0.2);
}

TEST_CASE("seqnn fit: per-sample weights multiply the class weights") {
  // Weighting every positive by 3 is the class weight {1, 3}: the same run, weight for weight.
  const Dataset d = order_task(100, 21);
  FitOptions options;
  options.max_epochs = 3;
  Network by_class(arch("lstm", 4, 6, 1), 3), by_sample(arch("lstm", 4, 6, 1), 3), plain(arch("lstm", 4, 6, 1), 3);
  options.class_weights = {1.0, 3.0};
  fit(by_class, d.x, d.y, options);
  options.class_weights = {1.0, 1.0};
  std::vector<double> sample_weights;
  for (int y : d.y) sample_weights.push_back(y == 1 ? 3.0 : 1.0);
  fit(by_sample, d.x, d.y, options, sample_weights);
  fit(plain, d.x, d.y, options);
  CHECK(by_sample.parameters() == by_class.parameters());
  CHECK(plain.parameters() != by_class.parameters());
}

TEST_CASE("seqnn fit: early stopping keeps the best validation epoch's weights") {
  // A small training set with a third of its labels flipped and a large network: the
  // validation loss falls while the pattern is learnt, then rises as the noise is memorised.
  Dataset d = order_task(200, 8);
  Rng flip(12);
  for (int& y : d.y)
    if (flip.uniform() < 0.33) y = 1 - y;
  Network net(arch("lstm", 4, 32, 2), 9);
  FitOptions options;
  options.max_epochs = 300;
  options.patience = 5;
  options.batch_size = 8;
  std::vector<std::vector<Eigen::MatrixXd>> weights_after;
  options.on_epoch = [&](const EpochReport&) {
    weights_after.push_back(net.parameters());
    return true;
  };
  const History h = fit(net, d.x, d.y, options);
  INFO("best epoch " << h.best_epoch << " of " << h.validation_loss.size());
  REQUIRE(h.stopped_early);
  REQUIRE(h.best_epoch > 1);
  const int epochs = static_cast<int>(h.validation_loss.size());
  CHECK(epochs == h.best_epoch + options.patience);
  const double best = h.validation_loss[static_cast<std::size_t>(h.best_epoch - 1)];
  for (double loss : h.validation_loss) CHECK(loss >= best);
  CHECK(h.validation_loss.front() > best);
  // The network ends with the best epoch's weights, not the last epoch's.
  CHECK(net.parameters() == weights_after[static_cast<std::size_t>(h.best_epoch - 1)]);
  CHECK(net.parameters() != weights_after.back());
}

TEST_CASE("seqnn fit: the callback can stop training") {
  const Dataset d = order_task(50, 3);
  Network net(arch("gru", 4, 4, 1), 1);
  FitOptions options;
  options.on_epoch = [](const EpochReport& r) { return r.epoch < 3; };
  const History h = fit(net, d.x, d.y, options);
  CHECK(h.train_loss.size() == 3);
}

TEST_CASE("seqnn fit: the same seeds give the same weights and another seed others") {
  const Dataset d = order_task(120, 4);
  FitOptions options;
  options.max_epochs = 3;
  auto run = [&](std::uint64_t init_seed, std::uint64_t fit_seed) {
    Network net(arch("bilstm", 4, 6, 2, 0.3), init_seed);
    FitOptions o = options;
    o.seed = fit_seed;
    fit(net, d.x, d.y, o);
    return net.parameters();
  };
  const auto a = run(1, 2);
  CHECK(a == run(1, 2));
  CHECK(a != run(1, 3));
  CHECK(a != run(5, 2));
}

TEST_CASE("seqnn fit: two networks trained on two threads at once end as when trained alone") {
  const Dataset d = order_task(150, 9);
  FitOptions options;
  options.max_epochs = 4;
  options.validation_fraction = 0.25;
  auto train = [&](const std::string& model, std::uint64_t seed) {
    Network net(arch(model, 4, 12, 2, 0.2), seed);
    FitOptions o = options;
    o.seed = seed;
    fit(net, d.x, d.y, o);
    return net.parameters();
  };
  const auto lstm_alone = train("bilstm", 1), gru_alone = train("gru", 2);
  std::vector<Eigen::MatrixXd> lstm_threaded, gru_threaded;
  std::thread a([&] { lstm_threaded = train("bilstm", 1); });
  std::thread b([&] { gru_threaded = train("gru", 2); });
  a.join();
  b.join();
  CHECK(lstm_threaded == lstm_alone);
  CHECK(gru_threaded == gru_alone);
}

TEST_CASE("seqnn fit: sequences of different lengths train together") {
  Dataset d = order_task(80, 6);
  for (std::size_t i = 0; i < d.x.size(); i += 3) d.x[i].conservativeResize(8, Eigen::NoChange);
  Network net(arch("lstm", 4, 6, 1), 1);
  FitOptions options;
  options.max_epochs = 2;
  const History h = fit(net, d.x, d.y, options);
  CHECK(h.train_loss.size() == 2);
  CHECK(std::isfinite(h.train_loss.back()));
}

TEST_CASE("seqnn fit: bad input is refused with the reason") {
  Network net(arch("lstm", 3, 4, 1), 1);
  Rng rng(1);
  std::vector<Sequence> x{seqnn_test::random_matrix(rng, 4, 3), seqnn_test::random_matrix(rng, 4, 3)};
  FitOptions options;
  CHECK_THROWS_WITH(fit(net, x, {0}, options), Catch::Contains("2 sequences but 1 labels"));
  CHECK_THROWS_WITH(fit(net, x, {0, 2}, options), Catch::Contains("label 2"));
  CHECK_THROWS_WITH(fit(net, x, {0, 1}, options, {1.0}), Catch::Contains("sample weights"));
  x[1] = seqnn_test::random_matrix(rng, 4, 5);
  CHECK_THROWS_WITH(fit(net, x, {0, 1}, options), Catch::Contains("5 features") && Catch::Contains("expects 3"));
  CHECK_THROWS_WITH(net.predict(x[1]), Catch::Contains("5 features"));
  Architecture bad = arch("gru", 3, 4, 4);
  CHECK_THROWS_WITH(Network(bad, 1), Catch::Contains("layers"));
  Architecture bad_name;
  CHECK_THROWS_WITH(set_model_name(bad_name, "transformer"), Catch::Contains("transformer"));
}

TEST_CASE("seqnn: gradient clipping scales to the norm as clip_grad_norm_ does") {
  std::vector<Eigen::MatrixXd> g{Eigen::MatrixXd::Constant(2, 2, 3.0), Eigen::MatrixXd::Constant(1, 1, 4.0)};
  const double norm = clip_gradient_norm(g, 2.0);
  CHECK(norm == Approx(std::sqrt(4 * 9.0 + 16.0)));
  CHECK(std::sqrt(g[0].squaredNorm() + g[1].squaredNorm()) == Approx(2.0).epsilon(1e-5));
  std::vector<Eigen::MatrixXd> small{Eigen::MatrixXd::Constant(1, 1, 0.1)};
  clip_gradient_norm(small, 2.0);
  CHECK(small[0](0, 0) == 0.1);
}

TEST_CASE("seqnn validation split: stratified and with groups never split across the two sides") {
  std::vector<int> labels;
  std::vector<std::string> groups;
  for (int s = 0; s < 20; ++s)
    for (int w = 0; w < 10 + s % 4; ++w) {
      labels.push_back((w + s) % 5 == 0 ? 1 : 0);
      groups.push_back("subject" + std::to_string(s));
    }
  Rng rng(4);
  const ValidationSplit plain = validation_split(labels, {}, 0.2, rng);
  CHECK(plain.train.size() + plain.validation.size() == labels.size());
  int positives = 0;
  for (std::size_t i : plain.validation) positives += labels[i];
  int all_positives = 0;
  for (int y : labels) all_positives += y;
  CHECK(positives == static_cast<int>(std::lround(0.2 * all_positives)));

  const ValidationSplit grouped = validation_split(labels, groups, 0.2, rng);
  CHECK(grouped.train.size() + grouped.validation.size() == labels.size());
  std::set<std::string> held, trained;
  for (std::size_t i : grouped.validation) held.insert(groups[i]);
  for (std::size_t i : grouped.train) trained.insert(groups[i]);
  for (const auto& g : held) CHECK(trained.count(g) == 0);
  CHECK(held.size() >= 2);
  CHECK(grouped.validation.size() >= labels.size() / 10);
  CHECK(grouped.validation.size() <= labels.size() * 3 / 10);
  CHECK_THROWS_WITH(validation_split(labels, {"a"}, 0.2, rng), Catch::Contains("groups"));
  CHECK_THROWS_WITH(validation_split(labels, std::vector<std::string>(labels.size(), "one"), 0.2, rng),
                    Catch::Contains("one group"));
}

TEST_CASE("seqnn fit: validation groups keep each subject on one side") {
  Dataset d = order_task(120, 13);
  std::vector<std::string> groups;
  for (std::size_t i = 0; i < d.x.size(); ++i) groups.push_back("s" + std::to_string(i / 10));
  Network net(arch("gru", 4, 6, 1), 2);
  FitOptions options;
  options.max_epochs = 2;
  options.validation_groups = groups;
  const History h = fit(net, d.x, d.y, options);
  CHECK(h.validation_loss.size() == 2);
  options.validation_groups.pop_back();
  CHECK_THROWS_WITH(fit(net, d.x, d.y, options), Catch::Contains("groups"));
}
