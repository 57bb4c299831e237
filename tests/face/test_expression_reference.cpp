// The C++ expression network against face-api's own JavaScript: the same crops (cut from the
// package's demo photos, written as PPM so both sides read identical pixels) go through
// plugins/detector/face_expression/tests/reference.js in Node (tfjs, cpu backend) and through
// vita::face_net::ExpressionNet; every probability must agree within 1e-3.
#include "face_test_support.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sstream>

namespace fs = std::filesystem;

TEST_CASE("the C++ expression probabilities match face-api's JavaScript within 1e-3", "[face][expression][node]") {
  vita::test::TempDir dir;
  const auto& crops = face_test::sample_crops();
  REQUIRE(crops.size() >= 10);

  std::string command =
      "node " + vita::test::shell_quote((fs::path(VITA_FACE_EXPRESSION_DIR) / "tests" / "reference.js").string());
  std::vector<fs::path> files;
  for (std::size_t i = 0; i < crops.size(); ++i) {
    const auto file = dir.path() / ("crop" + std::to_string(i) + ".ppm");
    face_test::write_ppm(file, face_test::crop_mat(crops[i]));
    files.push_back(file);
    command += " " + vita::test::shell_quote(file.string());
  }
  // stderr separately: tfjs prints a banner there.
  const auto result = vita::test::run_command(command + " 2>" + vita::test::shell_quote((dir.path() / "err").string()));
  INFO("node output:\n" << result.out);
  REQUIRE(result.status == 0);

  std::map<std::string, std::vector<double>> reference;
  std::istringstream lines(result.out);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] != '{') continue;
    const auto j = nlohmann::json::parse(line);
    if (j.contains("backend")) {
      CHECK(j["backend"] == "cpu");
      CHECK(j["labels"] == nlohmann::json(std::vector<std::string>(vita::face_net::kExpressionLabels.begin(),
                                                                   vita::face_net::kExpressionLabels.end())));
      continue;
    }
    reference[j["file"].get<std::string>()] = j["probabilities"].get<std::vector<double>>();
  }
  REQUIRE(reference.size() == crops.size());

  auto net = vita::face_net::ExpressionNet::load(face_test::model_dir());
  double worst = 0;
  for (std::size_t i = 0; i < crops.size(); ++i) {
    INFO(face_test::describe(crops[i]));
    const auto& want = reference.at(files[i].string());
    REQUIRE(want.size() == 7);
    const auto got = net.predict(face_test::crop(crops[i]));
    for (std::size_t k = 0; k < 7; ++k) {
      INFO(vita::face_net::kExpressionLabels[k] << ": C++ " << got[k] << ", JavaScript " << want[k]);
      CHECK(std::abs(got[k] - want[k]) <= 1e-3);
      worst = std::max(worst, std::abs(got[k] - want[k]));
    }
  }
}
