// Facial action features per frame at 640x480: 640x480 frames cut around the faces of
// face-api's demo photo sample1.jpg, dlib's 68 landmarks of each face (the input
// detector.face_action reads; timed as context, it is detector.face_landmarks' work), then
// the geometric estimator alone (during the neutral span, which recomputes medians, and after
// it), and the real plugin's on_message (landmark message in, 35 features out, per-second
// means) on one thread.
#include "node_bench.hpp"

#include "../face_action/face_action_support.hpp"
#include "../plugin/test_helpers.hpp"

#include <cstdio>
#include <stdexcept>

namespace vita_bench {

namespace {

constexpr double kFps = 15;  // the camera rate of configs/pipelines/vision-demo.toml

struct Box {
  int x, y, width, height;
};
// Faces in sample1.jpg (1920x1280), as in the face expression benchmark.
constexpr Box kBoxes[] = {{1476, 199, 203, 241}, {414, 355, 177, 240}, {838, 421, 186, 228}};

}  // namespace

nlohmann::json run_face_action(const Settings& settings) {
  const fs::path photo_file = fs::path(VITA_FACE_API_DIR) / "demo" / "sample1.jpg";
  const cv::Mat photo = cv::imread(photo_file.string(), cv::IMREAD_COLOR);
  if (photo.empty())
    throw std::runtime_error(photo_file.string() + ": cannot read (npm ci in plugins/detector/face_expression)");
  auto& predictor = face_action_test::shape_predictor();

  // 640x480 frames, each around one face, and that face's box inside the frame.
  std::vector<cv::Mat> frames;
  std::vector<dlib::rectangle> boxes;
  for (const Box& b : kBoxes) {
    const int x0 = std::clamp(b.x + b.width / 2 - 320, 0, photo.cols - 640);
    const int y0 = std::clamp(b.y + b.height / 2 - 240, 0, photo.rows - 480);
    frames.push_back(photo(cv::Rect(x0, y0, 640, 480)).clone());
    boxes.emplace_back(b.x - x0, b.y - y0, b.x - x0 + b.width - 1, b.y - y0 + b.height - 1);
  }
  const int runs = settings.quick ? 30 : 600;
  // One neutral span of 10 s at 15 fps = 150 frames (the median grows with it).
  const int span_frames = settings.quick ? 15 : 150;

  std::printf("\n== Facial action features per frame, 640x480 (one thread) ==\n");
  std::fflush(stdout);
  std::vector<vita::face_action::Landmarks> landmarks;
  std::vector<double> landmark_us;
  for (int i = 0; i < runs; ++i) {
    const std::size_t k = static_cast<std::size_t>(i) % frames.size();
    const dlib::cv_image<dlib::bgr_pixel> image(cvIplImage(frames[k]));
    const auto t0 = std::chrono::steady_clock::now();
    const auto shape = predictor(image, boxes[k]);
    landmark_us.push_back(us_since(t0));
    if (landmarks.size() < frames.size()) {
      vita::face_action::Landmarks l;
      for (std::size_t p = 0; p < 68; ++p)
        l[p] = {static_cast<double>(shape.part(static_cast<unsigned long>(p)).x()),
                static_cast<double>(shape.part(static_cast<unsigned long>(p)).y())};
      landmarks.push_back(l);
    }
  }

  // The estimator alone: the neutral span (frames 0..span-1), then after it.
  vita::face_action::EstimatorOptions options;
  options.baseline_s = span_frames / kFps;
  vita::face_action::ActionUnitEstimator estimator(options);
  std::vector<double> span_us, after_us;
  volatile double sink = 0;
  for (int i = 0; i < span_frames + runs; ++i) {
    const auto& l = landmarks[static_cast<std::size_t>(i) % landmarks.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const auto f = estimator.estimate(l, {}, i / kFps);
    (i < span_frames ? span_us : after_us).push_back(us_since(t0));
    sink = sink + f[8];
  }

  // The real plugin as the node host calls it: a landmark message in, the features out.
  auto node = configured_node("detector.face_action", {{"baseline_s", span_frames / kFps}});
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  std::vector<vita::Message> messages;
  for (int i = 0; i < span_frames + runs; ++i)
    messages.push_back(
        face_action_test::landmark_features(landmarks[static_cast<std::size_t>(i) % landmarks.size()], i / kFps)
            .to_message());
  std::vector<double> node_us;
  for (int i = 0; i < span_frames + runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    node->on_message(ctx, vita::Input{"landmarks", messages[static_cast<std::size_t>(i)], 0});
    if (i >= span_frames) node_us.push_back(us_since(t0));
    if (ctx.published.size() > 64) ctx.published.clear();
  }
  node->stop(ctx);

  const Stats lm = summarize(landmark_us), span = summarize(span_us), after = summarize(after_us),
              plugin = summarize(node_us);
  std::printf("  %-52s %8s %8s %8s %8s\n", "", "p50 us", "p90 us", "p99 us", "max us");
  auto row = [](const char* name, const Stats& s) {
    std::printf("  %-52s %8.1f %8.1f %8.1f %8.1f\n", name, s.p50, s.p90, s.p99, s.max);
  };
  row("context: dlib 68 landmarks on a face box", lm);
  row("estimator, during the neutral span (medians)", span);
  row("estimator, after the neutral span", after);
  row("plugin on_message (landmarks msg -> 35 features)", plugin);
  std::printf("  %d frames after a %d-frame neutral span; faces of %d-%d px in 640x480 frames\n", runs, span_frames,
              177, 203);
  std::fflush(stdout);
  return {{"frame", {{"width", 640}, {"height", 480}}}, {"runs", runs},
          {"neutral_span_frames", span_frames},         {"landmarks_dlib", to_json(lm)},
          {"estimator_during_span", to_json(span)},     {"estimator_after_span", to_json(after)},
          {"plugin_on_message", to_json(plugin)}};
}

}  // namespace vita_bench
