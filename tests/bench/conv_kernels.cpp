// face-api's convolution kernels on each kernel set this CPU can run (vita::face_net::kernels:
// generic = Eigen at the build's baseline ISA, avx2_fma and avx512 = the hand-written ones),
// on the layer shapes of the SSD MobileNet v1 and the expression network, then both networks
// whole: thread CPU time per call, and multiply-adds per second of it.
#include "bench.hpp"

#include "vita_face_net/conv_kernels.hpp"
#include "vita_face_net/conv_ops.hpp"
#include "vita_face_net/ssd_mobilenet.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita_bench {

namespace {

using vita::face_net::kernels::Isa;

struct GemmShape {
  const char* layer;
  int pixels, k, cout;
};
// matmul_bias as the networks call it: SSD's first convolution (3x3 patches, K = 27), its
// pointwise layers at each map size, an extra 3x3 layer, and the expression net's 1x1s.
constexpr GemmShape kGemmShapes[] = {
    {"ssd conv0 (3x3 patches)", 256 * 256, 27, 32},  {"ssd pair 1 pointwise", 256 * 256, 32, 64},
    {"ssd pair 3 pointwise", 128 * 128, 128, 128},   {"ssd pair 5 pointwise", 64 * 64, 256, 256},
    {"ssd pair 7 pointwise", 32 * 32, 512, 512},     {"ssd pair 13 pointwise", 16 * 16, 1024, 1024},
    {"ssd extra 1 (3x3 patches)", 8 * 8, 2304, 512}, {"expression block 1", 56 * 56, 32, 32},
    {"expression block 3", 14 * 14, 128, 128},       {"expression block 4", 7 * 7, 256, 256},
};

struct DepthwiseShape {
  const char* layer;
  int side, c, stride;
};
constexpr DepthwiseShape kDepthwiseShapes[] = {
    {"ssd pair 1", 256, 32, 1},        {"ssd pair 2", 256, 64, 2},        {"ssd pair 3", 128, 128, 1},
    {"ssd pair 5", 64, 256, 1},        {"ssd pair 7", 32, 512, 1},        {"ssd pair 13", 16, 1024, 1},
    {"expression block 1", 56, 32, 1}, {"expression block 2", 56, 32, 2}, {"expression block 4", 7, 256, 1},
};

std::vector<float> random_values(std::size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = value(rng);
  return v;
}

// Median thread CPU time of `call`, microseconds, over enough calls for `budget_us` of CPU.
template <typename Call>
double median_cpu_us(Call&& call, double budget_us, int min_runs) {
  call();  // warm the caches and the scratch buffers
  std::vector<double> us;
  double spent = 0;
  while (static_cast<int>(us.size()) < min_runs || spent < budget_us) {
    const double c0 = thread_cpu_us();
    call();
    us.push_back(thread_cpu_us() - c0);
    spent += us.back();
    if (us.size() >= 2000) break;
  }
  return summarize(us).p50;
}

vita::face_net::RgbImage demo_photo(const fs::path& face_api_dir) {
  const auto file = face_api_dir / "demo" / "sample1.jpg";
  const cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty())
    throw std::runtime_error(file.string() + ": cannot read (run npm ci in plugins/detector/face_expression)");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  vita::face_net::RgbImage im;
  im.width = rgb.cols;
  im.height = rgb.rows;
  for (int y = 0; y < rgb.rows; ++y)
    im.pixels.insert(im.pixels.end(), rgb.ptr<unsigned char>(y), rgb.ptr<unsigned char>(y) + rgb.cols * 3);
  return im;
}

}  // namespace

nlohmann::json run_conv_kernels(const Settings& settings) {
  std::vector<Isa> isas;
  for (Isa isa : {Isa::generic, Isa::avx2_fma, Isa::avx512})
    if (isa <= vita::face_net::kernels::detected_isa()) isas.push_back(isa);
  const Isa chosen = vita::face_net::kernels::active_isa();
  const double budget_us = settings.quick ? 2e3 : 3e5;
  const int min_runs = settings.quick ? 1 : 5;
  std::printf("\n== Convolution kernels (one thread, thread CPU time, median) ==\n");
  std::printf("  detected: %s; in use outside this section: %s\n",
              vita::face_net::kernels::isa_name(vita::face_net::kernels::detected_isa()),
              vita::face_net::kernels::isa_name(chosen));
  nlohmann::json out = {{"detected_isa", vita::face_net::kernels::isa_name(vita::face_net::kernels::detected_isa())},
                        {"active_isa", vita::face_net::kernels::isa_name(chosen)}};
  std::mt19937 rng(5);

  std::printf("  %-28s %-18s", "matmul_bias", "pixels x K x Cout");
  for (Isa isa : isas) std::printf(" %9s ms %6s", vita::face_net::kernels::isa_name(isa), "GMAC/s");
  std::printf("\n");
  for (const GemmShape& s : kGemmShapes) {
    const auto a = random_values(static_cast<std::size_t>(s.pixels) * s.k, rng);
    const vita::face_net::Tensor weights{{s.k, s.cout}, random_values(static_cast<std::size_t>(s.k) * s.cout, rng)};
    const vita::face_net::Tensor bias{{s.cout}, random_values(static_cast<std::size_t>(s.cout), rng)};
    std::vector<float> result(static_cast<std::size_t>(s.pixels) * s.cout);
    const double macs = static_cast<double>(s.pixels) * s.k * s.cout;
    const std::string shape = std::to_string(s.pixels) + "x" + std::to_string(s.k) + "x" + std::to_string(s.cout);
    std::printf("  %-28s %-18s", s.layer, shape.c_str());
    nlohmann::json row = {{"layer", s.layer}, {"pixels", s.pixels}, {"k", s.k}, {"cout", s.cout}};
    for (Isa isa : isas) {
      vita::face_net::kernels::set_active_isa(isa);
      const double us =
          median_cpu_us([&] { vita::face_net::matmul_bias(a.data(), s.pixels, s.k, weights, bias, result.data()); },
                        budget_us, min_runs);
      std::printf(" %12.3f %6.1f", us / 1e3, macs / us / 1e3);
      row[vita::face_net::kernels::isa_name(isa)] = {{"cpu_ms", us / 1e3}, {"gmac_per_s", macs / us / 1e3}};
    }
    std::printf("\n");
    out["matmul_bias"].push_back(row);
  }

  std::printf("  %-28s %-18s\n", "depthwise3x3", "side x C, stride");
  for (const DepthwiseShape& s : kDepthwiseShapes) {
    const auto in = random_values(static_cast<std::size_t>(s.side) * s.side * s.c, rng);
    const auto filter = random_values(static_cast<std::size_t>(9) * s.c, rng);
    const int side_out = vita::face_net::same_out(s.side, s.stride);
    std::vector<float> result(static_cast<std::size_t>(side_out) * side_out * s.c);
    const double macs = 9.0 * side_out * side_out * s.c;
    const std::string shape = std::to_string(s.side) + "x" + std::to_string(s.c) + " s" + std::to_string(s.stride);
    std::printf("  %-28s %-18s", s.layer, shape.c_str());
    nlohmann::json row = {{"layer", s.layer}, {"side", s.side}, {"c", s.c}, {"stride", s.stride}};
    for (Isa isa : isas) {
      vita::face_net::kernels::set_active_isa(isa);
      const double us = median_cpu_us(
          [&] { vita::face_net::depthwise3x3(in.data(), s.side, s.side, s.c, filter.data(), s.stride, result.data()); },
          budget_us, min_runs);
      std::printf(" %12.3f %6.1f", us / 1e3, macs / us / 1e3);
      row[vita::face_net::kernels::isa_name(isa)] = {{"cpu_ms", us / 1e3}, {"gmac_per_s", macs / us / 1e3}};
    }
    std::printf("\n");
    out["depthwise3x3"].push_back(row);
  }

  // The networks whole, on face-api's demo photo 1 (the SSD on the whole photo, the expression
  // network on its 112x112 input): forward passes only, no pre- or post-processing.
  const fs::path face_api = VITA_FACE_API_DIR;
  auto ssd = vita::face_net::SsdMobilenetV1::load(face_api / "model");
  auto expression = vita::face_net::ExpressionNet::load(face_api / "model");
  const auto photo = demo_photo(face_api);
  const auto ssd_input = vita::face_net::ssd_preprocess(photo);
  const auto expression_input = vita::face_net::preprocess(photo);
  std::printf("  %-47s", "network forward pass");
  for (Isa isa : isas) std::printf(" %9s ms", vita::face_net::kernels::isa_name(isa));
  std::printf("\n");
  volatile float sink = 0;
  for (const char* network : {"ssd_mobilenet_v1 (512x512)", "expression (112x112)"}) {
    const bool is_ssd = network[0] == 's';
    std::printf("  %-47s", network);
    nlohmann::json row = {{"network", network}};
    for (Isa isa : isas) {
      vita::face_net::kernels::set_active_isa(isa);
      const double us = median_cpu_us(
          [&] {
            sink = sink + (is_ssd ? ssd.forward(ssd_input).scores[0]
                                  : static_cast<float>(expression.predict_input(expression_input)[0]));
          },
          settings.quick ? 0 : (is_ssd ? 3e6 : 1e6), settings.quick ? 1 : 5);
      std::printf(" %12.2f", us / 1e3);
      row[vita::face_net::kernels::isa_name(isa)] = {{"cpu_ms", us / 1e3}};
    }
    std::printf("\n");
    out["networks"].push_back(row);
  }
  vita::face_net::kernels::set_active_isa(chosen);
  std::fflush(stdout);
  return out;
}

}  // namespace vita_bench
