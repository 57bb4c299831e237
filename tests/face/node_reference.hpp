// Shared by the detector tests that compare with face-api's own JavaScript: the demo photos as
// RGB, one run of plugins/detector/face_expression/tests/reference.js in Node over images
// written as PPM, so that both sides read identical pixels, and the comparison of boxes.
#pragma once

#include "face_test_support.hpp"

#include <vita_test/process.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace face_test {

// demo/sample<N>.jpg of face-api's package, RGB.
inline cv::Mat demo_rgb(int sample) {
  const auto file = face_api_dir() / "demo" / ("sample" + std::to_string(sample) + ".jpg");
  const cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(file.string() + ": cannot read (run npm ci in the plugin folder)");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

// What reference.js printed: its settings line (the one with "backend") and one line per
// image, in the order of the images given.
struct NodeRun {
  nlohmann::json settings;
  std::vector<nlohmann::json> images;
  std::vector<std::filesystem::path> files;  // the PPM files, for messages
};

// Writes `images` into `dir` and runs `node reference.js FLAGS FILE...`. Throws with Node's
// output when it fails or does not answer for every image.
inline NodeRun run_reference_js(const std::string& flags, const std::vector<cv::Mat>& images,
                                const std::filesystem::path& dir) {
  const auto script = std::filesystem::path(VITA_FACE_EXPRESSION_DIR) / "tests" / "reference.js";
  std::string command = "node " + vita::test::shell_quote(script.string()) + " " + flags;
  NodeRun run;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const auto file = dir / ("image" + std::to_string(i) + ".ppm");
    write_ppm(file, images[i]);
    run.files.push_back(file);
    command += " " + vita::test::shell_quote(file.string());
  }
  const auto result = vita::test::run_command(command + " 2>" + vita::test::shell_quote((dir / "err").string()));
  auto fail = [&](const std::string& what) {
    return std::runtime_error(command + ": " + what + "; output (first 2000 characters):\n" +
                              result.out.substr(0, 2000));
  };
  if (result.status != 0) throw fail("exit status " + std::to_string(result.status));
  std::map<std::string, nlohmann::json> by_file;
  std::istringstream lines(result.out);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] != '{') continue;
    auto j = nlohmann::json::parse(line);
    if (j.contains("backend")) {
      run.settings = std::move(j);
      continue;
    }
    // The key first: json's assignment takes its argument by value, so a move on the same
    // line would empty j before the key is read.
    const std::string file = j.at("file").get<std::string>();
    by_file[file] = std::move(j);
  }
  for (const auto& file : run.files) {
    const auto found = by_file.find(file.string());
    if (found == by_file.end()) throw fail("no line for " + file.string());
    run.images.push_back(std::move(found->second));
  }
  return run;
}

// The detector's faces against reference.js's for one image, in order: each edge within
// 1 px and the score within 1e-3. The number of faces compared.
template <typename Face>
std::size_t check_boxes_match_node(const std::vector<Face>& got, const nlohmann::json& faces) {
  for (std::size_t f = 0; f < got.size() && f < faces.size(); ++f) {
    const auto& w = faces[f];
    INFO("face " << f << ": C++ (" << got[f].x << ", " << got[f].y << ") " << got[f].width << "x" << got[f].height
                 << " score " << got[f].score << "; JavaScript " << w.dump());
    CHECK(std::abs(got[f].x - w["x"].get<double>()) <= 1.0);
    CHECK(std::abs(got[f].y - w["y"].get<double>()) <= 1.0);
    CHECK(std::abs(got[f].x + got[f].width - w["x"].get<double>() - w["width"].get<double>()) <= 1.0);
    CHECK(std::abs(got[f].y + got[f].height - w["y"].get<double>() - w["height"].get<double>()) <= 1.0);
    CHECK(std::abs(got[f].score - w["score"].get<double>()) <= 1e-3);
  }
  return std::min(got.size(), faces.size());
}

}  // namespace face_test
