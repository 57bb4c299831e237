// `vita train-rupture`: the paper's protocol run by the real tool on a small synthetic set
// (subject-independent folds, NearMiss and z-norm from the training side only), its report,
// a shuffled-label baseline the model must beat, and a model file detector.rupture loads.
#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>
#include <vita_rupture/data.hpp>
#include <vita_rupture/synth.hpp>
#include <vita_seqnn/model_file.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include "rupture_support.hpp"

#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
namespace r = vita::rupture;
using nlohmann::json;
using vita::test::TempDir;
using vita::test::rupture::slurp;

namespace {

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> cells;
  std::stringstream s(line);
  std::string cell;
  while (std::getline(s, cell, sep)) cells.push_back(cell);
  if (!line.empty() && line.back() == sep) cells.emplace_back();
  return cells;
}

// A CSV file as rows of column -> cell.
std::vector<std::map<std::string, std::string>> read_csv(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  const auto header = split(line, ',');
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    const auto cells = split(line, ',');
    REQUIRE(cells.size() == header.size());
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < cells.size(); ++i) row[header[i]] = cells[i];
    rows.push_back(row);
  }
  return rows;
}

vita::test::CommandResult train(const std::string& args) {
  return vita::test::run_command(std::string(VITA_EXE) + " train-rupture " + args);
}

// A small synthetic set: 60 recordings of 10 minutes, 20 subjects (5100 windows, about 300
// positive). Smaller sets leave a 2-fold training side too few ruptures to learn from.
struct SmallSet {
  TempDir dir;
  fs::path data = dir / "data";
  SmallSet() { r::write_synthetic({31, 60, 10, 20, 1}, data); }
};

const std::string kQuick = " --folds 2 --repeats 2 --seed 5 --hidden 16 --layers 1 --epochs 30 --lr 0.003 --quiet";

std::shared_ptr<vita::Node> detector(const fs::path& model) {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  return vita::test::configured_node(registry, "detector.rupture", {{"model", model.string()}});
}

}  // namespace

TEST_CASE("train-rupture: late-fusion BiLSTM beats the shuffled-label baseline, report and model") {
  SmallSet set;
  const fs::path model = set.dir / "out" / "rupture.vitaseqn";
  const auto run =
      train(set.data.string() + " --model bilstm --fusion late --baseline" + kQuick + " --out " + model.string());
  INFO(run.out);
  REQUIRE(run.status == 0);

  // The table: one row for the model, one for its shuffled-label baseline, the four measures.
  const auto rows = read_csv(model.parent_path() / "rupture-report.csv");
  REQUIRE(rows.size() == 2);
  const auto& real = rows[0];
  const auto& chance = rows[1];
  CHECK(real.at("model") == "bilstm");
  CHECK(real.at("fusion") == "late");
  CHECK(real.at("labels") == "true");
  CHECK(chance.at("labels") == "shuffled");
  for (const auto& row : rows) {
    CHECK(row.at("folds") == "4");
    for (const char* m : {"accuracy", "precision", "recall", "f1"}) {
      const double mean = std::stod(row.at(std::string(m) + "_mean"));
      const double sd = std::stod(row.at(std::string(m) + "_sd"));
      CHECK(mean >= 0);
      CHECK(mean <= 1);
      CHECK(sd >= 0);
    }
  }
  const double p = std::stod(real.at("precision_mean")), p0 = std::stod(chance.at("precision_mean"));
  const double rc = std::stod(real.at("recall_mean"));
  // Chance's precision is the share of positives whatever it flags, and its recall is the share
  // it flags (its threshold, chosen on shuffled labels, is arbitrary): the model must be
  // clearly more precise, find ruptures, and trade the two better (F1).
  CHECK(p > p0 + 0.05);
  CHECK(p > 2 * p0);
  CHECK(rc > 0.1);
  CHECK(std::stod(real.at("f1_mean")) > std::stod(chance.at("f1_mean")) + 0.05);

  const std::string md = slurp(model.parent_path() / "rupture-report.md");
  CHECK_THAT(md, Catch::Contains("| Model | Fusion | Accuracy | Precision | Recall | F1 |"));
  CHECK_THAT(md, Catch::Contains("| BiLSTM | late |"));
  CHECK_THAT(md, Catch::Contains("shuffled labels"));
  CHECK_THAT(md, Catch::Contains(" ± "));

  // Every fold used: no subject on both sides, and every subject tested once per repeat.
  const auto folds = read_csv(model.parent_path() / "rupture-folds.csv");
  std::map<std::string, std::multiset<std::string>> tested_per_repeat;
  std::size_t real_folds = 0;
  for (const auto& f : folds) {
    const auto train_side = split(f.at("train_subjects"), ';');
    const auto test_side = split(f.at("test_subjects"), ';');
    CHECK(!train_side.empty());
    CHECK(!test_side.empty());
    for (const auto& s : test_side) CHECK(std::find(train_side.begin(), train_side.end(), s) == train_side.end());
    if (f.at("labels") == "true") {
      ++real_folds;
      CHECK(train_side.size() + test_side.size() == 20);
      for (const auto& s : test_side) tested_per_repeat[f.at("repeat")].insert(s);
      CHECK(f.at("hidden") == "16");
    }
  }
  CHECK(real_folds == 4);
  for (const auto& [repeat, subjects] : tested_per_repeat) {
    CHECK(subjects.size() == 20);
    CHECK(std::set<std::string>(subjects.begin(), subjects.end()).size() == 20);
  }

  // The final model: what detector.rupture loads, and says it is synthetic.
  const auto file = vita::seqnn::load_model(model, {{"audio", r::audio_names()}, {"face", r::face_names()}});
  CHECK(file.metadata.at("fusion") == "late");
  CHECK(file.metadata.at("synthetic") == true);
  CHECK(file.metadata.at("late_rule") == "original");
  CHECK(file.metadata.at("window").at("length_s") == 10);
  CHECK(file.metadata.at("window").at("overlap_s") == 3);
  const double threshold = file.metadata.at("threshold");
  CHECK(threshold > 0);
  CHECK(threshold < 1);
  CHECK(file.metadata.at("hyper_parameters").at("hidden") == 16);
  CHECK(file.metadata.at("cv").at("folds") == 4);
  CHECK(file.network("audio").architecture().bidirectional);
  CHECK_NOTHROW(detector(model));
}

TEST_CASE("train-rupture: a seed gives the same report with any number of jobs, and early fusion loads") {
  SmallSet set;
  const std::string common = set.data.string() +
                             " --model gru --fusion early --folds 2 --repeats 1 --seed 8 "
                             "--hidden 8 --epochs 4 --search 2 --quiet";
  const auto one = train(common + " --jobs 1 --out " + (set.dir / "a" / "m.vitaseqn").string());
  INFO(one.out);
  REQUIRE(one.status == 0);
  const auto two = train(common + " --jobs 2 --out " + (set.dir / "b" / "m.vitaseqn").string());
  INFO(two.out);
  REQUIRE(two.status == 0);
  CHECK(slurp(set.dir / "a" / "m-report.csv") == slurp(set.dir / "b" / "m-report.csv"));
  CHECK(slurp(set.dir / "a" / "m-folds.csv") == slurp(set.dir / "b" / "m-folds.csv"));
  // The search's choices per fold are in the report, within the searched space.
  for (const auto& f : read_csv(set.dir / "a" / "m-folds.csv")) {
    CHECK(std::set<std::string>{"32", "64", "128"}.count(f.at("hidden")) == 1);
    const int layers = std::stoi(f.at("layers"));
    CHECK(layers >= 1);
    CHECK(layers <= 3);
    const double lr = std::stod(f.at("learning_rate"));
    CHECK(lr >= 1e-4);
    CHECK(lr <= 1e-2);
  }
  const auto model = set.dir / "a" / "m.vitaseqn";
  std::vector<std::string> both = r::audio_names();
  both.insert(both.end(), r::face_names().begin(), r::face_names().end());
  const auto file = vita::seqnn::load_model(model, {{"early", both}});
  CHECK(file.metadata.at("fusion") == "early");
  CHECK_NOTHROW(detector(model));
}

TEST_CASE("train-rupture: --all writes one table of every model and fusion, with --progress") {
  TempDir dir;
  r::write_synthetic({12, 8, 3, 4, 1}, dir / "data");
  const auto run =
      train((dir / "data").string() + " --all --folds 2 --repeats 1 --hidden 4 --epochs 2 --progress --out " +
            (dir / "all.vitaseqn").string());
  INFO(run.out);
  REQUIRE(run.status == 0);
  CHECK_THAT(run.out, Catch::Contains("fold 1/24"));
  std::set<std::pair<std::string, std::string>> rows;
  for (const auto& row : read_csv(dir / "all-report.csv")) rows.insert({row.at("model"), row.at("fusion")});
  CHECK(rows.size() == 12);
  for (const char* model : {"lstm", "gru", "bilstm"})
    for (const char* fusion : {"audio", "face", "early", "late"}) CHECK(rows.count({model, fusion}) == 1);
  const auto file = vita::seqnn::load_model(dir / "all.vitaseqn");
  CHECK(file.metadata.at("cv").at("folds") == 2);
  CHECK_NOTHROW(detector(dir / "all.vitaseqn"));
}

TEST_CASE("train-rupture: bad arguments exit 2 with a message, bad data exit 1 with file and line") {
  TempDir dir;
  const std::string out = " --out " + (dir / "m.vitaseqn").string();
  struct Bad {
    std::string args, says;
  };
  for (const auto& bad : std::vector<Bad>{{out, "DATA"},
                                          {"d --fusion late", "--out"},
                                          {"d --model rnn --fusion late" + out, "rnn"},
                                          {"d --model lstm --fusion both" + out, "both"},
                                          {"d --model" + out, "--model"},
                                          {"d --fusion late --folds 1" + out, "--folds"},
                                          {"d --fusion late --repeats x" + out, "--repeats"},
                                          {"d --fusion late --search -2" + out, "--search"},
                                          {"d --fusion late --near-miss 4" + out, "--near-miss"},
                                          {"d --fusion late --jobs 0" + out, "--jobs"},
                                          {"d --fusion late --dropout 1.5" + out, "--dropout"},
                                          {"d --fusion late --window-s 1" + out, "--window-s"},
                                          {"d --fusion late --window-s 8 --overlap-s 8" + out, "--overlap-s"},
                                          {"d --fusion late --late-rule vote" + out, "vote"},
                                          {"d --fusion late --frobnicate" + out, "--frobnicate"}}) {
    const auto run = train(bad.args);
    INFO(bad.args << "\n" << run.out);
    CHECK(run.status == 2);
    CHECK_THAT(run.out, Catch::Contains(bad.says));
  }

  const fs::path data = dir / "data";
  r::write_synthetic({3, 2, 1, 2, 1}, data);
  {
    // Line 3 of one recording gets a cell that is not a number.
    const fs::path file = data / "s01-r1.csv";
    std::stringstream in(slurp(file));
    std::string text, line;
    for (int n = 1; std::getline(in, line); ++n) {
      if (n == 3) line.replace(line.find(',', line.find(',') + 1) + 1, 1, "x");
      text += line + "\n";
    }
    std::ofstream(file) << text;
  }
  const auto run = train(data.string() + " --fusion late" + out);
  INFO(run.out);
  CHECK(run.status == 1);
  CHECK_THAT(run.out, Catch::Contains("s01-r1.csv:3"));
  CHECK(!fs::exists(dir / "m.vitaseqn"));
  const auto missing = train((dir / "nowhere").string() + " --fusion late" + out);
  CHECK(missing.status == 1);
  CHECK_THAT(missing.out, Catch::Contains("nowhere"));
}

TEST_CASE("train-rupture: --window-s, --overlap-s and --late-rule reach the model the detector cuts and fuses by") {
  TempDir dir;
  r::write_synthetic({14, 8, 3, 8, 1}, dir / "data");
  const auto model = dir / "w.vitaseqn";
  const auto run = train((dir / "data").string() +
                         " --folds 2 --repeats 1 --hidden 4 --epochs 2 --window-s 8 --overlap-s 2 --late-rule mean"
                         " --quiet --out " +
                         model.string());
  INFO(run.out);
  REQUIRE(run.status == 0);
  const auto file = vita::seqnn::load_model(model);
  CHECK(file.metadata.at("window") == nlohmann::json({{"length_s", 8}, {"overlap_s", 2}}));
  CHECK(file.metadata.at("late_rule") == "mean");
  // The detector cuts 8 s windows every 6 s from this model.
  auto node = detector(model);
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  std::vector<std::string> voice = {"t_s"};
  for (const auto& n : r::audio_names()) voice.push_back(n);
  for (int s = 0; s < 30; ++s) {
    vita::msg::FeatureVector f;
    f.names = voice;
    f.values = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(voice.size()), 0.1 * s);
    f.header.steady_ns = 1'000'000'000LL * (100 + s);
    node->on_message(ctx, vita::Input{"audio", f.to_message()});
  }
  std::vector<double> starts;
  for (const auto& [port, message] : ctx.published)
    if (port == "probability") starts.push_back(vita::msg::Event::from_message(message).data.at("start_s"));
  CHECK(starts == std::vector<double>{0, 6, 12, 18});  // [24, 32) is not over at 29 s
}
