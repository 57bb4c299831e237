// `vita train-rupture`: the paper's training and evaluation protocol for the interaction-
// rupture detector (docs/rupture.md, "Training and evaluation"): repeated stratified
// subject-independent cross-validation with z-norm and NearMiss from each training fold only,
// an optional random search on the training folds, the report as Markdown and CSV, and the
// final model trained on all data, in the file detector.rupture loads.
#include "common.hpp"

#include <vita_rupture/data.hpp>
#include <vita_rupture/folds.hpp>
#include <vita_rupture/near_miss.hpp>
#include <vita_rupture/normalise.hpp>
#include <vita_rupture/windows.hpp>
#include <vita_seqnn/fusion.hpp>
#include <vita_seqnn/model_file.hpp>
#include <vita_seqnn/train.hpp>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <numeric>
#include <set>
#include <sstream>
#include <thread>

#include <unistd.h>

namespace vita::cli {
namespace {

namespace rupture = vita::rupture;
namespace seqnn = vita::seqnn;
namespace fs = std::filesystem;
using nlohmann::json;

const char* kTrainRuptureHelp = R"(vita train-rupture DATA --out MODEL [options]

Trains and evaluates the interaction-rupture detector as the paper did (docs/rupture.md,
"Training and evaluation"). DATA is a directory of per-recording CSV files (docs/rupture.md,
"Data format"). Per fold of a 5-fold stratified subject-independent cross-validation repeated
10 times: z-normalisation and NearMiss from the training fold only, training with early
stopping on held-out training subjects, and accuracy, precision, recall and F1 on the test
fold. The report (mean +- sd over the folds, Markdown and CSV, with every fold's subjects and
hyper-parameters) goes next to MODEL; MODEL is then trained on all data, in the file
detector.rupture loads.
  --model M          lstm, gru or bilstm; default bilstm (the paper's best)
  --fusion F         audio, face, early or late; default late (the paper's choice)
  --all              every model x fusion, one table; MODEL is the row of best mean F1
  --baseline         also --model with --fusion on shuffled training labels (chance)
  --search N         N trials of random search per fold, on the training fold only
                     (hidden 32/64/128, layers 1-3, dropout 0-0.5, learning rate 1e-4..1e-2,
                     epochs 20-100); default 0: the hyper-parameters below (which
                     the search's draws replace)
  --hidden N         default 64      --layers N     default 1 (1-3)
  --dropout X        default 0.2     --lr X         default 0.001
  --epochs N         the most epochs; early stopping usually ends sooner; default 50
  --window-s N       window length in seconds; default 10 (the paper's)
  --overlap-s N      overlap of consecutive windows; default 3 (the paper's)
  --late-rule R      late fusion: original (p_audio < 0.5 ? min : max, the original's),
                     mean, min or max; default original
  --folds N          default 5       --repeats N    default 10
  --seed N           the same seed gives the same report; default 1
  --near-miss V      NearMiss version 1, 2 or 3 (the paper's was 1), or 0: none, the
                     classes weighed instead; default 3, the best on the synthetic set
  --jobs N           folds trained at once; default the number of cores
  --report DIR       where the report goes; default MODEL's folder
  --progress         a progress line on stderr even when it is not a terminal
  --quiet            no progress and no summary
  --out MODEL        the model file to write; required

Exit codes: 0 done, 1 the data could not be read or training failed, 2 usage.
)";

const std::vector<std::string> kModels = {"lstm", "gru", "bilstm"};
const std::vector<std::string> kFusions = {"audio", "face", "early", "late"};

struct Hyper {
  int hidden = 64;
  int layers = 1;
  double dropout = 0.2;
  double learning_rate = 1e-3;
  int max_epochs = 50;

  bool operator<(const Hyper& o) const {
    return std::tie(hidden, layers, dropout, learning_rate, max_epochs) <
           std::tie(o.hidden, o.layers, o.dropout, o.learning_rate, o.max_epochs);
  }
};

struct Options {
  std::string data, out, report_dir;
  std::vector<std::string> models{"bilstm"}, fusions{"late"};
  bool all = false, baseline = false, progress = false, quiet = false;
  int search = 0, near_miss = 3, jobs = 0;  // NearMiss 3: see docs/rupture.md, the measure
  Hyper hyper;
  rupture::FoldOptions folds;
  rupture::WindowOptions window;  // also the model's metadata.window: the detector cuts the same
  seqnn::LateFusion late;         // also its metadata.late_rule
};

// One row of the table: a model, a fusion, and true or shuffled training labels.
struct Config {
  std::string model, fusion;
  bool shuffled = false;
};

struct Metrics {
  double accuracy = 0, precision = 0, recall = 0, f1 = 0;
};

Metrics metrics(const std::vector<double>& p, const std::vector<int>& y, double threshold) {
  double tp = 0, fp = 0, fn = 0, tn = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const bool yes = p[i] >= threshold;
    (yes ? (y[i] ? tp : fp) : (y[i] ? fn : tn)) += 1;
  }
  Metrics m;
  m.accuracy = p.empty() ? 0 : (tp + tn) / static_cast<double>(p.size());
  m.precision = tp + fp > 0 ? tp / (tp + fp) : 0;
  m.recall = tp + fn > 0 ? tp / (tp + fn) : 0;
  m.f1 = m.precision + m.recall > 0 ? 2 * m.precision * m.recall / (m.precision + m.recall) : 0;
  return m;
}

// The progress line: folds done, what each worker is at, and the time left.
class Progress {
 public:
  Progress(bool on, std::size_t total, int workers) : on_(on), total_(total), status_(workers) {
    if (on_) printer_ = std::thread([this] { run(); });
  }
  ~Progress() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    if (printer_.joinable()) printer_.join();
    if (on_) std::cerr << "\r\033[K" << std::flush;
  }
  void set(int worker, std::string status) {
    std::lock_guard lock(mutex_);
    status_[static_cast<std::size_t>(worker)] = std::move(status);
  }
  void fold_done() {
    std::lock_guard lock(mutex_);
    ++done_;
  }

 private:
  void run() {
    std::unique_lock lock(mutex_);
    do {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      std::string line = "fold " + std::to_string(std::min(done_ + 1, total_)) + "/" + std::to_string(total_);
      for (const auto& s : status_)
        if (!s.empty()) line += " | " + s;
      if (done_ > 0) {
        const long left = std::lround(elapsed / static_cast<double>(done_) * static_cast<double>(total_ - done_));
        line += " | ETA " + std::to_string(left / 60) + "m" + std::to_string(left % 60) + "s";
      }
      std::cerr << "\r\033[K" << line.substr(0, 160) << std::flush;
    } while (!wake_.wait_for(lock, std::chrono::milliseconds(500), [this] { return stop_; }));
  }
  bool on_;
  std::size_t total_, done_ = 0;
  std::vector<std::string> status_;
  bool stop_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::thread printer_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// The early-fusion input of a window as detector.rupture builds it live: audio then face per
// second, a missing modality replaced by the network's mean (0 once normalised).
seqnn::Sequence early_input(const rupture::Window& w, const Eigen::RowVectorXd& mean) {
  return seqnn::early_fusion_input(w.audio, w.has_audio, w.face, w.has_face, mean);
}

// The networks a fusion needs, by the names detector.rupture looks for.
std::vector<std::string> network_names(const std::string& fusion) {
  if (fusion == "late") return {"audio", "face"};
  if (fusion == "early") return {"early"};
  return {fusion};
}

struct Trained {
  seqnn::Model model;
  std::size_t kept = 0;  // training windows NearMiss kept
  std::string epochs;    // each network's best epoch, ';' between them
};

// What one training run needs from the caller.
struct TrainJob {
  const std::vector<rupture::Window>* windows;
  const std::vector<int>* labels;  // per window: the true labels or a shuffled copy
  std::string model, fusion;
  int near_miss = 3;
  std::uint64_t seed = 1;
  std::function<void(const std::string& network, const seqnn::EpochReport&)> on_epoch;
};

// z-norm and NearMiss from `train` only, then the fusion's networks on the windows kept. A
// window without a modality trains the other modality's network only (late, unimodal: live,
// that network alone or no probability); for early fusion its missing features are the
// training mean, as the live node feeds them.
Trained train_networks(const TrainJob& job, const std::vector<std::size_t>& train, const Hyper& hyper) {
  const auto& windows = *job.windows;
  const auto stats = rupture::fit_zstats(windows, train);
  std::vector<rupture::Window> normalised;
  normalised.reserve(train.size());
  for (std::size_t i : train) {
    normalised.push_back(windows[i]);
    normalised.back().label = (*job.labels)[i];
  }
  rupture::apply_zstats(stats, normalised);
  std::vector<std::size_t> local(train.size());
  std::iota(local.begin(), local.end(), std::size_t{0});
  rupture::NearMissOptions nm;
  nm.version = job.near_miss;
  std::vector<std::size_t> kept;
  if (job.near_miss == 0) kept = train;
  else
    for (std::size_t k : rupture::under_sample(normalised, local, nm, rupture::Inputs::both)) kept.push_back(train[k]);
  normalised.clear();

  Trained out;
  out.kept = kept.size();
  std::uint64_t seed = job.seed;
  for (const auto& name : network_names(job.fusion)) {
    const bool audio = name == "audio", face = name == "face";
    Eigen::RowVectorXd mean, sd;
    std::vector<std::string> inputs;
    if (audio || face) {
      mean = audio ? stats.audio_mean : stats.face_mean;
      sd = audio ? stats.audio_sd : stats.face_sd;
      inputs = audio ? rupture::audio_names() : rupture::face_names();
    } else {
      mean.resize(stats.audio_mean.size() + stats.face_mean.size());
      sd.resize(mean.size());
      mean << stats.audio_mean, stats.face_mean;
      sd << stats.audio_sd, stats.face_sd;
      inputs = rupture::audio_names();
      inputs.insert(inputs.end(), rupture::face_names().begin(), rupture::face_names().end());
    }
    std::vector<seqnn::Sequence> x;
    std::vector<int> y;
    std::vector<std::string> groups;
    for (std::size_t i : kept) {
      const auto& w = windows[i];
      if ((audio && !w.has_audio) || (face && !w.has_face)) continue;
      x.push_back(audio ? w.audio : face ? w.face : early_input(w, mean));
      y.push_back((*job.labels)[i]);
      groups.push_back(w.subject);
    }
    if (x.empty()) throw std::runtime_error("no training window has the " + name + " features");
    seqnn::Architecture arch;
    seqnn::set_model_name(arch, job.model);
    arch.inputs = static_cast<int>(mean.size());
    arch.hidden = hyper.hidden;
    arch.layers = hyper.layers;
    arch.dropout = hyper.dropout;
    seqnn::Network net(arch, ++seed);
    net.set_inputs(inputs);
    net.set_normalisation(mean, sd);
    seqnn::FitOptions fit;
    fit.max_epochs = hyper.max_epochs;
    fit.learning_rate = hyper.learning_rate;
    fit.seed = ++seed;
    // Without NearMiss the classes are unbalanced: each weighs as much as the other instead.
    if (job.near_miss == 0) fit.class_weights = seqnn::balanced_class_weights(y);
    // Early stopping holds out whole subjects (a subject's windows overlap in time).
    if (std::set<std::string>(groups.begin(), groups.end()).size() >= 2) fit.validation_groups = groups;
    else fit.validation_fraction = 0;
    if (job.on_epoch)
      fit.on_epoch = [&](const seqnn::EpochReport& e) {
        job.on_epoch(name, e);
        return true;
      };
    const auto history = seqnn::fit(net, x, y, fit);
    out.epochs +=
        (out.epochs.empty() ? "" : ";") +
        std::to_string(history.best_epoch > 0 ? history.best_epoch : static_cast<int>(history.train_loss.size()));
    out.model.networks.push_back({name, std::move(net)});
  }
  return out;
}

// p(rupture) per window as detector.rupture computes it; 0 where the model gives none.
std::vector<double> predict(const seqnn::Model& model, const std::string& fusion, const seqnn::LateFusion& late,
                            const std::vector<rupture::Window>& windows, const std::vector<std::size_t>& which) {
  std::map<std::string, seqnn::Predictor> predictors;
  for (const auto& n : model.networks) predictors.emplace(n.name, seqnn::Predictor(n.network));
  std::vector<double> p;
  p.reserve(which.size());
  for (std::size_t i : which) {
    const auto& w = windows[i];
    if (fusion == "early") {
      p.push_back(w.has_audio || w.has_face
                      ? predictors.at("early").predict(early_input(w, model.network("early").mean()))
                      : 0.0);
      continue;
    }
    std::optional<double> pa, pf;
    if (w.has_audio && predictors.count("audio")) pa = predictors.at("audio").predict(w.audio);
    if (w.has_face && predictors.count("face")) pf = predictors.at("face").predict(w.face);
    const auto fused = fusion == "late" ? seqnn::fuse_late(pa, pf, late) : fusion == "audio" ? pa : pf;
    p.push_back(fused.value_or(0.0));
  }
  return p;
}

Hyper draw(seqnn::Rng& rng) {
  static const int hidden[] = {32, 64, 128};
  Hyper h;
  h.hidden = hidden[rng.below(3)];
  h.layers = 1 + static_cast<int>(rng.below(3));
  h.dropout = rng.uniform(0.0, 0.5);
  h.learning_rate = std::pow(10.0, rng.uniform(-4.0, -2.0));
  h.max_epochs = 20 + static_cast<int>(rng.below(81));
  return h;
}

// Precision first, as the paper chose: the threshold (0.05 to 0.95 by 0.01) of best F1 among
// those whose precision is at least their recall; if none has, the best F1 of all.
double choose_threshold(const std::vector<double>& p, const std::vector<int>& y) {
  double best_t = 0.5, best_f1 = -1, any_t = 0.5, any_f1 = -1;
  for (int k = 5; k <= 95; ++k) {
    const double t = k / 100.0;
    const auto m = metrics(p, y, t);
    if (m.f1 > any_f1) {
      any_f1 = m.f1;
      any_t = t;
    }
    if (m.precision > 0 && m.precision >= m.recall && m.f1 > best_f1) {
      best_f1 = m.f1;
      best_t = t;
    }
  }
  return best_f1 >= 0 ? best_t : any_t;
}

struct FoldResult {
  Hyper hyper;
  Metrics metrics;
  double threshold = 0.5;  // chosen on the inner split of the training side
  std::vector<double> p;   // per test window
  std::size_t kept = 0;
  std::string epochs;
};

std::uint64_t mix(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  seqnn::Rng rng(seed * 0x9E3779B97F4A7C15ULL + a * 1000003ULL + b);
  return rng.next();
}

// The labels a job trains on: the true ones, or for the baseline the training fold's labels
// permuted among its windows (the test fold keeps its true labels).
std::vector<int> training_labels(const std::vector<int>& labels, const std::vector<std::size_t>& train, bool shuffled,
                                 std::uint64_t seed) {
  std::vector<int> out = labels;
  if (!shuffled) return out;
  seqnn::Rng rng(seed);
  std::vector<std::size_t> order = train;
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
  for (std::size_t k = 0; k < train.size(); ++k) out[train[k]] = labels[order[k]];
  return out;
}

// One outer fold: on an inner subject-independent split of its training side, the search's
// trials (or the given hyper-parameters) and the threshold; then training on the whole
// training side, and the test side's measures at that threshold.
FoldResult run_fold(const Options& o, const Config& c, const rupture::Fold& fold,
                    const std::vector<rupture::Window>& windows, const std::vector<int>& labels, std::uint64_t seed,
                    const std::function<void(const std::string&)>& status) {
  const auto train_labels = training_labels(labels, fold.train, c.shuffled, seed);
  TrainJob job{&windows, &train_labels, c.model, c.fusion, o.near_miss, seed, {}};
  std::string trial;
  job.on_epoch = [&](const std::string& net, const seqnn::EpochReport& e) {
    status(trial + net + " epoch " + std::to_string(e.epoch) + "/" + std::to_string(e.max_epochs));
  };
  // The inner subject-independent split of the training side: held-out subjects to choose
  // the hyper-parameters and the threshold on (in-sample scores of the positives, which
  // NearMiss keeps all of, would put the threshold too high).
  std::vector<std::string> subjects;
  std::vector<int> inner_labels;
  for (std::size_t i : fold.train) {
    subjects.push_back(windows[i].subject);
    inner_labels.push_back(train_labels[i]);
  }
  const int inner_folds = std::min(4, static_cast<int>(std::set<std::string>(subjects.begin(), subjects.end()).size()));
  if (inner_folds < 2) throw std::runtime_error("a training fold needs at least 2 subjects");
  const auto inner = rupture::make_folds(subjects, inner_labels, {inner_folds, 1, seed}).front();
  std::vector<std::size_t> inner_train, inner_test;
  for (std::size_t k : inner.train) inner_train.push_back(fold.train[k]);
  for (std::size_t k : inner.test) inner_test.push_back(fold.train[k]);
  std::vector<int> inner_y;
  for (std::size_t i : inner_test) inner_y.push_back(train_labels[i]);

  FoldResult r;
  seqnn::Rng rng(seed ^ 0x5EA7C4ULL);
  double best = -1;
  const int trials = std::max(1, o.search);
  for (int t = 0; t < trials; ++t) {
    const Hyper h = o.search > 0 ? draw(rng) : o.hyper;
    trial = o.search > 0 ? "trial " + std::to_string(t + 1) + "/" + std::to_string(o.search) + " " : "inner ";
    const auto trained = train_networks(job, inner_train, h);
    const auto p = predict(trained.model, c.fusion, o.late, windows, inner_test);
    const double cut = choose_threshold(p, inner_y);
    const double f1 = metrics(p, inner_y, cut).f1;
    if (f1 > best) {
      best = f1;
      r.hyper = h;
      r.threshold = cut;
    }
  }
  trial = "";
  const auto trained = train_networks(job, fold.train, r.hyper);
  r.kept = trained.kept;
  r.epochs = trained.epochs;
  r.p = predict(trained.model, c.fusion, o.late, windows, fold.test);
  std::vector<int> y;
  for (std::size_t i : fold.test) y.push_back(labels[i]);
  r.metrics = metrics(r.p, y, r.threshold);
  return r;
}

struct Summary {
  Metrics mean, sd;
};

Summary summarise(const std::vector<FoldResult>& results) {
  Summary s;
  const double n = static_cast<double>(results.size());
  auto field = [](Metrics& m, int k) -> double& {
    return k == 0 ? m.accuracy : k == 1 ? m.precision : k == 2 ? m.recall : m.f1;
  };
  for (int k = 0; k < 4; ++k) {
    double sum = 0, sq = 0;
    for (auto r : results) sum += field(r.metrics, k);
    const double mean = sum / n;
    for (auto r : results) sq += std::pow(field(r.metrics, k) - mean, 2);
    field(s.mean, k) = mean;
    field(s.sd, k) = std::sqrt(sq / n);  // population sd, as numpy's std
  }
  return s;
}

// The final model's hyper-parameters from the folds' choices: the most frequent hidden size and
// depth (ties: the better mean F1), and the median dropout, learning rate and epochs of the
// folds that chose them.
Hyper consensus(const std::vector<FoldResult>& results) {
  std::map<std::pair<int, int>, std::vector<const FoldResult*>> by_shape;
  for (const auto& r : results) by_shape[{r.hyper.hidden, r.hyper.layers}].push_back(&r);
  const std::vector<const FoldResult*>* chosen = nullptr;
  double chosen_f1 = -1;
  for (const auto& [shape, rs] : by_shape) {
    double f1 = 0;
    for (const auto* r : rs) f1 += r->metrics.f1 / static_cast<double>(rs.size());
    if (!chosen || rs.size() > chosen->size() || (rs.size() == chosen->size() && f1 > chosen_f1)) {
      chosen = &rs;
      chosen_f1 = f1;
    }
  }
  auto median = [&](auto get) {
    std::vector<double> v;
    for (const auto* r : *chosen) v.push_back(get(r->hyper));
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  Hyper h = chosen->front()->hyper;
  h.dropout = median([](const Hyper& x) { return x.dropout; });
  h.learning_rate = median([](const Hyper& x) { return x.learning_rate; });
  h.max_epochs = static_cast<int>(median([](const Hyper& x) { return x.max_epochs; }));
  return h;
}

std::string display_name(const std::string& model) {
  return model == "bilstm" ? "BiLSTM" : model == "gru" ? "GRU" : "LSTM";
}

std::string fixed(double x, int digits = 4) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

std::string general(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

std::string joined(const std::set<std::string>& s) {
  std::string out;
  for (const auto& x : s) out += (out.empty() ? "" : ";") + x;
  return out;
}

bool parse_double(const std::string& s, double& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

// A README.md whose first line (its title) says the data are synthetic, as `vita rupture-data
// synth` writes it.
bool says_synthetic(const fs::path& data) {
  std::ifstream in(data / "README.md");
  std::string line;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::transform(line.begin(), line.end(), line.begin(), [](unsigned char ch) { return std::tolower(ch); });
    return line.find("synthetic") != std::string::npos;
  }
  return false;
}

int parse(const Args& args, Options& o) {
  std::string model, fusion;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--all" || a == "--baseline" || a == "--progress" || a == "--quiet") {
      (a == "--all" ? o.all : a == "--baseline" ? o.baseline : a == "--progress" ? o.progress : o.quiet) = true;
      continue;
    }
    if (a.rfind("--", 0) != 0) {
      if (!o.data.empty()) return usage_error("one DATA directory only, got '" + a + "' too", kTrainRuptureHelp);
      o.data = a;
      continue;
    }
    static const std::set<std::string> valued = {"--model",    "--fusion",    "--search",   "--hidden", "--layers",
                                                 "--dropout",  "--lr",        "--epochs",   "--folds",  "--repeats",
                                                 "--seed",     "--near-miss", "--jobs",     "--report", "--out",
                                                 "--window-s", "--overlap-s", "--late-rule"};
    if (!valued.count(a)) return usage_error("unknown option '" + a + "'", kTrainRuptureHelp);
    if (i + 1 >= args.size()) return usage_error(a + " needs a value", kTrainRuptureHelp);
    const std::string& v = args[++i];
    long long n = 0;
    double x = 0;
    auto integer = [&](long long lo, long long hi, int& out) {
      if (!parse_int(v, n) || n < lo || n > hi) return false;
      out = static_cast<int>(n);
      return true;
    };
    auto range = [&](long long lo, long long hi) {
      return usage_error(
          a + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'",
          kTrainRuptureHelp);
    };
    if (a == "--model") {
      if (std::find(kModels.begin(), kModels.end(), v) == kModels.end())
        return usage_error("--model must be lstm, gru or bilstm, got '" + v + "'", kTrainRuptureHelp);
      model = v;
    } else if (a == "--fusion") {
      if (std::find(kFusions.begin(), kFusions.end(), v) == kFusions.end())
        return usage_error("--fusion must be audio, face, early or late, got '" + v + "'", kTrainRuptureHelp);
      fusion = v;
    } else if (a == "--out" || a == "--report") {
      (a == "--out" ? o.out : o.report_dir) = v;
    } else if (a == "--dropout") {
      if (!parse_double(v, x) || x < 0 || x >= 1)
        return usage_error("--dropout must be a number in [0, 1), got '" + v + "'", kTrainRuptureHelp);
      o.hyper.dropout = x;
    } else if (a == "--lr") {
      if (!parse_double(v, x) || x <= 0 || x > 1)
        return usage_error("--lr must be a number in (0, 1], got '" + v + "'", kTrainRuptureHelp);
      o.hyper.learning_rate = x;
    } else if (a == "--seed") {
      if (!parse_int(v, n) || n < 0)
        return usage_error("--seed must be an integer >= 0, got '" + v + "'", kTrainRuptureHelp);
      o.folds.seed = static_cast<std::uint64_t>(n);
    } else if (a == "--search") {
      if (!integer(0, 10000, o.search)) return range(0, 10000);
    } else if (a == "--hidden") {
      if (!integer(1, 1024, o.hyper.hidden)) return range(1, 1024);
    } else if (a == "--layers") {
      if (!integer(1, 3, o.hyper.layers)) return range(1, 3);
    } else if (a == "--epochs") {
      if (!integer(1, 10000, o.hyper.max_epochs)) return range(1, 10000);
    } else if (a == "--folds") {
      if (!integer(2, 100, o.folds.folds)) return range(2, 100);
    } else if (a == "--repeats") {
      if (!integer(1, 100, o.folds.repeats)) return range(1, 100);
    } else if (a == "--near-miss") {
      if (!integer(0, 3, o.near_miss)) return range(0, 3);
    } else if (a == "--jobs") {
      if (!integer(1, 256, o.jobs)) return range(1, 256);
    } else if (a == "--window-s") {
      if (!integer(2, 600, o.window.length_s)) return range(2, 600);
    } else if (a == "--overlap-s") {
      if (!integer(0, 599, o.window.overlap_s)) return range(0, 599);
    } else if (a == "--late-rule") {
      try {
        o.late = seqnn::parse_late_fusion(v);
      } catch (const std::exception& e) {
        return usage_error(std::string("--late-rule: ") + e.what(), kTrainRuptureHelp);
      }
    }
  }
  if (o.data.empty()) return usage_error("train-rupture needs DATA, a directory of recordings", kTrainRuptureHelp);
  if (o.window.overlap_s >= o.window.length_s)
    return usage_error("--overlap-s must be less than --window-s (" + std::to_string(o.window.length_s) + ")",
                       kTrainRuptureHelp);
  if (o.out.empty()) return usage_error("train-rupture needs --out MODEL", kTrainRuptureHelp);
  if (!model.empty()) o.models = {model};
  if (!fusion.empty()) o.fusions = {fusion};
  if (o.jobs == 0) o.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return -1;
}

int cmd_train_rupture(const Args& args) {
  Options o;
  if (const int code = parse(args, o); code >= 0) return code;
  const fs::path out = o.out;
  const fs::path report_dir = o.report_dir.empty() ? out.parent_path() : fs::path(o.report_dir);
  const std::string stem = out.stem().string();

  std::vector<rupture::Window> windows;
  std::vector<rupture::Fold> folds;
  std::size_t recordings = 0;
  try {
    const auto loaded = rupture::load_directory(o.data);
    recordings = loaded.size();
    windows = rupture::make_windows(loaded, o.window);
    if (windows.empty())
      throw std::runtime_error(o.data + ": no recording is long enough for one " + std::to_string(o.window.length_s) +
                               " s window");
    folds = rupture::make_folds(rupture::subjects_of(windows), rupture::labels_of(windows), o.folds);
  } catch (const std::exception& e) {
    std::cerr << "vita train-rupture: " << e.what() << "\n";
    return kInvalid;
  }
  const auto labels = rupture::labels_of(windows);
  const bool synthetic = says_synthetic(o.data);

  std::vector<Config> configs;
  for (const auto& m : o.all ? kModels : o.models)
    for (const auto& f : o.all ? kFusions : o.fusions) configs.push_back({m, f, false});
  if (o.baseline) configs.push_back({o.models.front(), o.fusions.front(), true});

  // Every (row, fold) is a job; a worker takes the next one, so the 2 cores stay busy. Seeds
  // come from the job's row and fold, so the report does not depend on --jobs.
  const std::size_t total = configs.size() * folds.size();
  std::vector<FoldResult> results(total);
  std::vector<std::string> errors(total);
  std::atomic<std::size_t> next{0};
  {
    Progress progress(!o.quiet && (o.progress || ::isatty(2)), total, o.jobs);
    auto worker = [&](int id) {
      for (std::size_t j; (j = next++) < total;) {
        const Config& c = configs[j / folds.size()];
        const rupture::Fold& fold = folds[j % folds.size()];
        const std::string what = c.model + " " + c.fusion + (c.shuffled ? " (shuffled)" : "") + " r" +
                                 std::to_string(fold.repeat + 1) + "f" + std::to_string(fold.fold + 1) + " ";
        try {
          results[j] = run_fold(o, c, fold, windows, labels, mix(o.folds.seed, j / folds.size(), j % folds.size()),
                                [&](const std::string& s) { progress.set(id, what + s); });
        } catch (const std::exception& e) {
          errors[j] = what + ": " + e.what();
        }
        progress.fold_done();
      }
      progress.set(id, "");
    };
    std::vector<std::thread> threads;
    for (int w = 0; w < std::min<int>(o.jobs, static_cast<int>(total)); ++w) threads.emplace_back(worker, w);
    for (auto& t : threads) t.join();
  }
  for (const auto& e : errors)
    if (!e.empty()) {
      std::cerr << "vita train-rupture: " << e << "\n";
      return kInvalid;
    }

  // The report.
  std::vector<Summary> summaries;
  for (std::size_t c = 0; c < configs.size(); ++c)
    summaries.push_back(summarise({results.begin() + static_cast<long>(c * folds.size()),
                                   results.begin() + static_cast<long>((c + 1) * folds.size())}));
  std::ostringstream csv, md, per_fold;
  csv << "model,fusion,labels,folds,accuracy_mean,accuracy_sd,precision_mean,precision_sd,recall_mean,recall_sd,f1_"
         "mean,f1_sd\n";
  md << "# Interaction-rupture detection: cross-validation\n\n"
     << "Data: " << o.data << " (" << recordings << " recordings, " << windows.size() << " windows, "
     << std::count(labels.begin(), labels.end(), 1) << " positive)" << (synthetic ? ", SYNTHETIC" : "") << ". "
     << o.folds.folds << "-fold stratified subject-independent cross-validation repeated " << o.folds.repeats
     << " times (seed " << o.folds.seed << "), z-normalisation and NearMiss " << o.near_miss
     << " from each training fold only; "
     << (o.search > 0 ? std::to_string(o.search) + " random-search trials per fold on the training fold"
                      : std::string("fixed hyper-parameters"))
     << ". Mean ± sd over the " << folds.size()
     << " folds, each at its threshold chosen on its training side (precision first: the best F1 among "
        "thresholds with precision >= recall, on held-out training subjects).\n\n"
     << "| Model | Fusion | Accuracy | Precision | Recall | F1 |\n|---|---|---|---|---|---|\n";
  for (std::size_t c = 0; c < configs.size(); ++c) {
    const auto& s = summaries[c];
    const Config& cf = configs[c];
    csv << cf.model << "," << cf.fusion << "," << (cf.shuffled ? "shuffled" : "true") << "," << folds.size();
    md << "| " << display_name(cf.model) << " | " << cf.fusion << (cf.shuffled ? " (shuffled labels)" : "");
    for (const auto& [m, sd] : {std::pair{s.mean.accuracy, s.sd.accuracy}, std::pair{s.mean.precision, s.sd.precision},
                                std::pair{s.mean.recall, s.sd.recall}, std::pair{s.mean.f1, s.sd.f1}}) {
      csv << "," << fixed(m) << "," << fixed(sd);
      md << " | " << fixed(m, 2) << " ± " << fixed(sd, 2);
    }
    csv << "\n";
    md << " |\n";
  }
  per_fold << "model,fusion,labels,repeat,fold,hidden,layers,dropout,learning_rate,max_epochs,best_epochs,threshold,"
              "accuracy,"
              "precision,recall,f1,train_windows,train_kept,test_windows,train_subjects,test_subjects\n";
  for (std::size_t j = 0; j < total; ++j) {
    const Config& c = configs[j / folds.size()];
    const rupture::Fold& fold = folds[j % folds.size()];
    const FoldResult& r = results[j];
    std::set<std::string> train_subjects, test_subjects;
    for (std::size_t i : fold.train) train_subjects.insert(windows[i].subject);
    for (std::size_t i : fold.test) test_subjects.insert(windows[i].subject);
    per_fold << c.model << "," << c.fusion << "," << (c.shuffled ? "shuffled" : "true") << "," << fold.repeat + 1 << ","
             << fold.fold + 1 << "," << r.hyper.hidden << "," << r.hyper.layers << "," << general(r.hyper.dropout)
             << "," << general(r.hyper.learning_rate) << "," << r.hyper.max_epochs << "," << r.epochs << ","
             << fixed(r.threshold, 2) << "," << fixed(r.metrics.accuracy) << "," << fixed(r.metrics.precision) << ","
             << fixed(r.metrics.recall) << "," << fixed(r.metrics.f1) << "," << fold.train.size() << "," << r.kept
             << "," << fold.test.size() << "," << joined(train_subjects) << "," << joined(test_subjects) << "\n";
  }
  md << "\nEvery fold's subjects, hyper-parameters and measures: " << stem << "-folds.csv.\n";

  // The final model: the row of best mean F1 (the one row unless --all), on all data.
  std::size_t best = 0;
  for (std::size_t c = 1; c < configs.size(); ++c)
    if (!configs[c].shuffled && summaries[c].mean.f1 > summaries[best].mean.f1) best = c;
  const Config& chosen = configs[best];
  std::vector<FoldResult> chosen_results(results.begin() + static_cast<long>(best * folds.size()),
                                         results.begin() + static_cast<long>((best + 1) * folds.size()));
  std::vector<double> pooled_p;
  std::vector<int> pooled_y;
  for (std::size_t f = 0; f < folds.size(); ++f) {
    pooled_p.insert(pooled_p.end(), chosen_results[f].p.begin(), chosen_results[f].p.end());
    for (std::size_t i : folds[f].test) pooled_y.push_back(labels[i]);
  }
  const double threshold = choose_threshold(pooled_p, pooled_y);
  const Hyper hyper = o.search > 0 ? consensus(chosen_results) : o.hyper;
  const auto at_threshold = metrics(pooled_p, pooled_y, threshold);
  md << "\nFinal model: " << display_name(chosen.model) << " " << chosen.fusion << ", hidden " << hyper.hidden
     << ", layers " << hyper.layers << ", dropout " << general(hyper.dropout) << ", learning rate "
     << general(hyper.learning_rate) << ", at most " << hyper.max_epochs
     << " epochs, trained on all windows; threshold " << fixed(threshold, 2)
     << " (precision first: the best F1 among thresholds with precision >= recall on the pooled cross-validation "
        "predictions: precision "
     << fixed(at_threshold.precision, 2) << ", recall " << fixed(at_threshold.recall, 2) << ").\n";
  if (synthetic)
    md << "\n**The data are synthetic**: this model detects the synthetic set's made-up signatures, not real "
          "ruptures.\n";
  try {
    fs::create_directories(report_dir);
    for (const auto& [name, text] :
         {std::pair{stem + "-report.csv", csv.str()}, std::pair{stem + "-report.md", md.str()},
          std::pair{stem + "-folds.csv", per_fold.str()}}) {
      std::ofstream file(report_dir / name, std::ios::trunc);
      file << text;
      if (!file.flush()) throw std::runtime_error((report_dir / name).string() + ": cannot be written");
    }

    std::vector<std::size_t> all(windows.size());
    std::iota(all.begin(), all.end(), std::size_t{0});
    TrainJob job{&windows, &labels, chosen.model, chosen.fusion, o.near_miss, mix(o.folds.seed, 1000, best), {}};
    auto trained = train_networks(job, all, hyper);
    const auto& s = summaries[best];
    auto measure = [&](double m, double sd) { return json{{"mean", m}, {"sd", sd}}; };
    trained.model.metadata = {
        {"fusion", chosen.fusion},
        {"model", chosen.model},
        {"window", {{"length_s", o.window.length_s}, {"overlap_s", o.window.overlap_s}}},
        {"threshold", threshold},
        {"late_rule", seqnn::late_fusion_name(o.late)},
        {"synthetic", synthetic},
        {"near_miss", o.near_miss},
        {"hyper_parameters",
         {{"hidden", hyper.hidden},
          {"layers", hyper.layers},
          {"dropout", hyper.dropout},
          {"learning_rate", hyper.learning_rate},
          {"max_epochs", hyper.max_epochs},
          {"search_trials", o.search}}},
        {"cv",
         {{"folds", folds.size()},
          {"k", o.folds.folds},
          {"repeats", o.folds.repeats},
          {"seed", o.folds.seed},
          {"threshold", "per fold, precision first on its training side"},
          {"accuracy", measure(s.mean.accuracy, s.sd.accuracy)},
          {"precision", measure(s.mean.precision, s.sd.precision)},
          {"recall", measure(s.mean.recall, s.sd.recall)},
          {"f1", measure(s.mean.f1, s.sd.f1)}}},
        {"trained_on", {{"data", o.data}, {"recordings", recordings}, {"windows", windows.size()}}}};
    if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
    seqnn::save_model(out, trained.model);
  } catch (const std::exception& e) {
    std::cerr << "vita train-rupture: " << e.what() << "\n";
    return kInvalid;
  }
  if (!o.quiet) {
    std::cout << md.str().substr(md.str().find("| Model"));
    std::cout << "train-rupture: wrote " << out.string() << " and " << (report_dir / (stem + "-report.md")).string()
              << (synthetic ? " (synthetic data: not a model of real ruptures)" : "") << "\n";
  }
  return kOk;
}

const CommandRegistration registration({"train-rupture",
                                        "vita train-rupture DATA --model lstm|gru|bilstm --fusion "
                                        "audio|face|early|late [--search N] [--all] --out MODEL",
                                        kTrainRuptureHelp, &cmd_train_rupture});

}  // namespace
}  // namespace vita::cli
