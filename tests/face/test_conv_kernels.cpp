// conv_ops' kernels (depthwise3x3, patches3x3, matmul_bias) against plain scalar loops written
// from their definitions, on every kernel set this CPU can run: the generic (Eigen) one, and
// the AVX2+FMA and AVX-512 ones when it has them (set_active_isa forces each in turn). Shapes
// include odd sizes, strides 1 and 2, and channel counts that are not multiples of the vector
// widths, so the kernels' edge paths run. Also: every kernel set gives the networks the same
// outputs.
#include "face_test_support.hpp"

#include "vita_face_net/conv_kernels.hpp"
#include "vita_face_net/conv_ops.hpp"
#include "vita_face_net/ssd_mobilenet.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace {

using vita::face_net::kernels::Isa;

// The kernel sets this machine can run.
std::vector<Isa> runnable_isas() {
  std::vector<Isa> isas;
  for (Isa isa : {Isa::generic, Isa::avx2_fma, Isa::avx512})
    if (isa <= vita::face_net::kernels::detected_isa()) isas.push_back(isa);
  return isas;
}

// Puts the kernel choice back as the other tests expect it (the detected one).
struct IsaGuard {
  explicit IsaGuard(Isa isa) { vita::face_net::kernels::set_active_isa(isa); }
  ~IsaGuard() { vita::face_net::kernels::set_active_isa(vita::face_net::kernels::detected_isa()); }
  IsaGuard(const IsaGuard&) = delete;
  IsaGuard& operator=(const IsaGuard&) = delete;
};

std::vector<float> random_values(std::size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = value(rng);
  return v;
}

// in[iy][ix][ch] of an h x w x c map, 0 outside it ('same' padding's zeros).
float at(const std::vector<float>& in, int h, int w, int c, int iy, int ix, int ch) {
  if (iy < 0 || iy >= h || ix < 0 || ix >= w) return 0.0f;
  return in[(static_cast<std::size_t>(iy) * w + ix) * c + ch];
}

struct Reference {
  std::vector<double> value;      // the exact result, in double
  std::vector<double> magnitude;  // the sum of |term|: what float rounding is relative to
};

Reference reference_depthwise(const std::vector<float>& in, int h, int w, int c, const std::vector<float>& filter,
                              int stride) {
  const int oh = vita::face_net::same_out(h, stride), ow = vita::face_net::same_out(w, stride);
  const int pad_y = vita::face_net::same_pad_before(h, oh, stride, 3),
            pad_x = vita::face_net::same_pad_before(w, ow, stride, 3);
  Reference r;
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int ch = 0; ch < c; ++ch) {
        double sum = 0, magnitude = 0;
        for (int ky = 0; ky < 3; ++ky)
          for (int kx = 0; kx < 3; ++kx) {
            const double term =
                static_cast<double>(at(in, h, w, c, oy * stride + ky - pad_y, ox * stride + kx - pad_x, ch)) *
                filter[(ky * 3 + kx) * c + ch];
            sum += term;
            magnitude += std::abs(term);
          }
        r.value.push_back(sum);
        r.magnitude.push_back(magnitude);
      }
  return r;
}

Reference reference_matmul_bias(const std::vector<float>& a, int m, int k, const std::vector<float>& b,
                                const std::vector<float>& bias) {
  const int n = static_cast<int>(bias.size());
  Reference r;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      double sum = bias[j], magnitude = std::abs(bias[j]);
      for (int p = 0; p < k; ++p) {
        const double term =
            static_cast<double>(a[static_cast<std::size_t>(i) * k + p]) * b[static_cast<std::size_t>(p) * n + j];
        sum += term;
        magnitude += std::abs(term);
      }
      r.value.push_back(sum);
      r.magnitude.push_back(magnitude);
    }
  return r;
}

// Each float result within a few float roundings of the sum of its terms' magnitudes.
void check_close(const std::vector<float>& got, const Reference& want) {
  REQUIRE(got.size() == want.value.size());
  std::size_t bad = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double tolerance = 1e-6 * (1.0 + want.magnitude[i]);
    if (!(std::abs(got[i] - want.value[i]) <= tolerance)) {
      if (bad++ < 5)
        FAIL_CHECK("value " << i << ": got " << got[i] << ", want " << want.value[i] << " +- " << tolerance);
    }
  }
  CHECK(bad == 0);
}

struct MapShape {
  int h, w, c;
};
// Odd and even sides, 1-pixel maps, channel counts below, at and past multiples of 8.
const std::vector<MapShape> kMapShapes = {{1, 1, 1},    {1, 1, 8},   {2, 3, 5},   {3, 3, 9},   {4, 4, 16},
                                          {5, 7, 3},    {7, 9, 13},  {8, 8, 24},  {9, 4, 31},  {11, 13, 17},
                                          {16, 16, 32}, {13, 6, 40}, {17, 17, 7}, {6, 21, 64}, {28, 28, 33}};

}  // namespace

TEST_CASE("depthwise3x3 matches the scalar definition on every kernel set", "[face][kernels]") {
  for (const Isa isa : runnable_isas()) {
    IsaGuard guard(isa);
    std::mt19937 rng(7);
    for (const MapShape& s : kMapShapes)
      for (const int stride : {1, 2}) {
        INFO(vita::face_net::kernels::isa_name(isa) << ": " << s.h << "x" << s.w << "x" << s.c << " stride " << stride);
        const auto in = random_values(static_cast<std::size_t>(s.h) * s.w * s.c, rng);
        const auto filter = random_values(static_cast<std::size_t>(9) * s.c, rng);
        const int oh = vita::face_net::same_out(s.h, stride), ow = vita::face_net::same_out(s.w, stride);
        // Garbage in the output first: the kernel must write every value, not add to it.
        std::vector<float> out(static_cast<std::size_t>(oh) * ow * s.c, 1e6f);
        vita::face_net::depthwise3x3(in.data(), s.h, s.w, s.c, filter.data(), stride, out.data());
        check_close(out, reference_depthwise(in, s.h, s.w, s.c, filter, stride));
      }
  }
}

TEST_CASE("matmul_bias matches the scalar definition on every kernel set", "[face][kernels]") {
  struct Shape {
    int m, k, n;
  };
  // Rows past and below the 6- and 12-row micro-kernels, columns past and below 16 and 32,
  // depths past the 256-deep blocks, row counts past the 96-row blocks (and the shapes the
  // networks use: K = 27 for the first 3x3 convolution).
  const std::vector<Shape> shapes = {{1, 1, 1},     {1, 3, 7},      {5, 3, 7},     {6, 16, 16},  {7, 27, 32},
                                     {13, 300, 17}, {37, 513, 45},  {100, 9, 16},  {6, 256, 15}, {97, 257, 33},
                                     {200, 64, 12}, {11, 1024, 18}, {3, 2304, 24}, {96, 32, 64}, {193, 96, 128},
                                     {25, 40, 31},  {12, 8, 33},    {50, 17, 48}};
  for (const Isa isa : runnable_isas()) {
    IsaGuard guard(isa);
    std::mt19937 rng(11);
    for (const Shape& s : shapes) {
      INFO(vita::face_net::kernels::isa_name(isa) << ": " << s.m << "x" << s.k << " times " << s.k << "x" << s.n);
      const auto a = random_values(static_cast<std::size_t>(s.m) * s.k, rng);
      vita::face_net::Tensor weights{{s.k, s.n}, random_values(static_cast<std::size_t>(s.k) * s.n, rng)};
      vita::face_net::Tensor bias{{s.n}, random_values(static_cast<std::size_t>(s.n), rng)};
      std::vector<float> out(static_cast<std::size_t>(s.m) * s.n, 1e6f);
      vita::face_net::matmul_bias(a.data(), s.m, s.k, weights, bias, out.data());
      check_close(out, reference_matmul_bias(a, s.m, s.k, weights.values, bias.values));
    }
  }
}

TEST_CASE("patches3x3 lays out each output pixel's 3x3 window, zeros outside", "[face][kernels]") {
  std::mt19937 rng(3);
  for (const MapShape& s : kMapShapes)
    for (const int stride : {1, 2}) {
      INFO(s.h << "x" << s.w << "x" << s.c << " stride " << stride);
      const auto in = random_values(static_cast<std::size_t>(s.h) * s.w * s.c, rng);
      const int oh = vita::face_net::same_out(s.h, stride), ow = vita::face_net::same_out(s.w, stride);
      const int pad_y = vita::face_net::same_pad_before(s.h, oh, stride, 3);
      const int pad_x = vita::face_net::same_pad_before(s.w, ow, stride, 3);
      std::vector<float> rows(5, 1e6f);  // the function sizes it
      vita::face_net::patches3x3(in.data(), s.h, s.w, s.c, stride, rows);
      std::vector<float> want;
      for (int oy = 0; oy < oh; ++oy)
        for (int ox = 0; ox < ow; ++ox)
          for (int ky = 0; ky < 3; ++ky)
            for (int kx = 0; kx < 3; ++kx)
              for (int ch = 0; ch < s.c; ++ch)
                want.push_back(at(in, s.h, s.w, s.c, oy * stride + ky - pad_y, ox * stride + kx - pad_x, ch));
      CHECK(rows == want);
    }
}

TEST_CASE("the kernel choice: VITA_FACE_KERNELS values and what the CPU allows", "[face][kernels]") {
  using vita::face_net::kernels::isa_from_setting;
  const Isa detected = vita::face_net::kernels::detected_isa();
  CHECK(isa_from_setting("generic") == Isa::generic);
  CHECK(isa_from_setting("auto") == detected);
  CHECK(isa_from_setting("") == detected);
  // A named set is a ceiling: never more than the CPU has.
  CHECK(isa_from_setting("avx512") == detected);
  CHECK(isa_from_setting("avx2_fma") == std::min(detected, Isa::avx2_fma));
  CHECK_THROWS_WITH(isa_from_setting("sse4"),
                    Catch::Matchers::Contains("VITA_FACE_KERNELS") && Catch::Matchers::Contains("'sse4'"));
  {
    IsaGuard guard(Isa::generic);
    CHECK(vita::face_net::kernels::active_isa() == Isa::generic);
  }
  CHECK(vita::face_net::kernels::active_isa() == detected);
  if (detected < Isa::avx512)
    CHECK_THROWS_WITH(vita::face_net::kernels::set_active_isa(Isa::avx512), Catch::Matchers::Contains("avx512"));
}

TEST_CASE("every kernel set gives the networks the generic kernels' outputs", "[face][kernels]") {
  const auto isas = runnable_isas();
  if (isas.size() < 2) {
    WARN("this CPU has neither AVX2+FMA nor AVX-512: only the generic kernels run");
    return;
  }
  SECTION("expression probabilities") {
    auto net = vita::face_net::ExpressionNet::load(face_test::model_dir());
    for (const auto& crop : face_test::sample_crops()) {
      INFO(face_test::describe(crop));
      const auto image = face_test::crop(crop);
      vita::face_net::Expressions generic{};
      {
        IsaGuard guard(Isa::generic);
        generic = net.predict(image);
      }
      for (std::size_t i = 1; i < isas.size(); ++i) {
        INFO(vita::face_net::kernels::isa_name(isas[i]));
        IsaGuard guard(isas[i]);
        const auto fast = net.predict(image);
        for (std::size_t k = 0; k < generic.size(); ++k) CHECK(std::abs(fast[k] - generic[k]) <= 1e-5);
      }
    }
  }
  SECTION("SSD anchor scores and boxes on a demo photo") {
    auto net = vita::face_net::SsdMobilenetV1::load(face_test::model_dir());
    const auto input = vita::face_net::ssd_preprocess(face_test::crop({1, 0, 0, 1920, 1280, "other"}));
    vita::face_net::SsdMobilenetV1::Output generic;
    {
      IsaGuard guard(Isa::generic);
      generic = net.forward(input);
    }
    for (std::size_t i = 1; i < isas.size(); ++i) {
      INFO(vita::face_net::kernels::isa_name(isas[i]));
      IsaGuard guard(isas[i]);
      const auto fast = net.forward(input);
      REQUIRE(fast.scores.size() == generic.scores.size());
      double worst_score = 0, worst_coordinate = 0;
      for (std::size_t a = 0; a < fast.scores.size(); ++a) {
        worst_score = std::max(worst_score, static_cast<double>(std::abs(fast.scores[a] - generic.scores[a])));
        for (int c = 0; c < 4; ++c)
          worst_coordinate =
              std::max(worst_coordinate, static_cast<double>(std::abs(fast.boxes[a][c] - generic.boxes[a][c])));
      }
      CHECK(worst_score <= 1e-4);
      CHECK(worst_coordinate <= 1e-4);  // relative to the input's side: a twentieth of a pixel
    }
  }
}
