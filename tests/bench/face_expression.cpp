// Face expression inference per crop: detector.face_expression's network (preprocessing,
// four dense blocks, classifier) on face crops cut from face-api's demo photos, on one thread
// (Eigen is built without OpenMP, so the work runs on the calling thread's core). Wall time
// and that thread's CPU time per crop; preprocessing alone as a second row.
#include "bench.hpp"

#include "vita_face_net/expression_net.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <stdexcept>

namespace vita_bench {

namespace {

// Face boxes in demo/sample1.jpg (as in tests/face): sizes from 90x101 to 203x241.
struct Box {
  int x, y, width, height;
};
constexpr Box kBoxes[] = {{1476, 199, 203, 241}, {414, 355, 177, 240}, {838, 421, 186, 228}, {1530, 260, 90, 101}};

std::vector<vita::face_net::RgbImage> load_crops(const fs::path& face_api_dir) {
  const auto file = face_api_dir / "demo" / "sample1.jpg";
  const cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty())
    throw std::runtime_error(file.string() + ": cannot read (run npm ci in plugins/detector/face_expression)");
  std::vector<vita::face_net::RgbImage> crops;
  for (const Box& b : kBoxes) {
    cv::Mat rgb;
    cv::cvtColor(bgr(cv::Rect(b.x, b.y, b.width, b.height)), rgb, cv::COLOR_BGR2RGB);
    vita::face_net::RgbImage im;
    im.width = rgb.cols;
    im.height = rgb.rows;
    for (int y = 0; y < rgb.rows; ++y)
      im.pixels.insert(im.pixels.end(), rgb.ptr<unsigned char>(y), rgb.ptr<unsigned char>(y) + rgb.cols * 3);
    crops.push_back(std::move(im));
  }
  return crops;
}

}  // namespace

nlohmann::json run_face_expression(const Settings& settings) {
  const fs::path face_api = VITA_FACE_API_DIR;
  auto net = vita::face_net::ExpressionNet::load(face_api / "model");
  const auto crops = load_crops(face_api);
  const int warmup = settings.quick ? 3 : 20;
  const int runs = settings.quick ? 20 : 400;

  std::printf("\n== Face expression inference per crop (one thread) ==\n");
  std::fflush(stdout);
  volatile double sink = 0;  // keeps the results alive
  for (int i = 0; i < warmup; ++i) sink = sink + net.predict(crops[static_cast<std::size_t>(i) % crops.size()])[0];

  std::vector<double> wall_us, cpu_us, pre_us;
  for (int i = 0; i < runs; ++i) {
    const auto& crop = crops[static_cast<std::size_t>(i) % crops.size()];
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    sink = sink + net.predict(crop)[1];
    const auto t1 = std::chrono::steady_clock::now();
    const double c1 = thread_cpu_us();
    wall_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    cpu_us.push_back(c1 - c0);
    const auto p0 = std::chrono::steady_clock::now();
    sink = sink + vita::face_net::preprocess(crop)[0];
    pre_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - p0).count());
  }
  const Stats wall = summarize(wall_us), cpu = summarize(cpu_us), pre = summarize(pre_us);
  std::printf("  %-36s %8s %8s %8s %8s\n", "", "p50 ms", "p90 ms", "p99 ms", "max ms");
  auto row = [](const char* name, const Stats& s) {
    std::printf("  %-36s %8.2f %8.2f %8.2f %8.2f\n", name, s.p50 / 1e3, s.p90 / 1e3, s.p99 / 1e3, s.max / 1e3);
  };
  row("crop -> 7 probabilities (wall)", wall);
  row("crop -> 7 probabilities (thread CPU)", cpu);
  row("preprocessing only (wall)", pre);
  std::printf("  %zu runs over %zu crops of 90x101 to 203x241 px; %.0f crops/s at the p50\n", wall.n, crops.size(),
              1e6 / wall.p50);
  std::fflush(stdout);
  return {{"runs", wall.n},
          {"crops", crops.size()},
          {"input_side", vita::face_net::kInputSide},
          {"per_crop_wall", to_json(wall)},
          {"per_crop_thread_cpu", to_json(cpu)},
          {"preprocess_wall", to_json(pre)}};
}

}  // namespace vita_bench
