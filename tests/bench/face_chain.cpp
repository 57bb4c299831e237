// The face chain per 640x480 frame on one thread: dlib's HOG detection (the whole frame, and
// the tracked region that detector.face scans with search_margin), the 68 landmarks and head
// pose, the expression network on the coachee's box, and the whole chain as the pipeline wires
// it (detector.face -> face_landmarks -> face_expression on the coachee: vita::vision::FaceChain
// with coachee_only); then the same detection and whole chain with detector.face's
// ssd_mobilenet backend (face-api's SSD MobileNet v1), fewer runs as each takes ~20x longer;
// then detection (whole frame at input 512 and 160, tracked region at 160) and the whole chain
// with the tiny_face backend (face-api's tiny face detector), detector.face's default. Frames:
// three 640x480 views of face-api's demo photos, each a 960x720 region around a frontal face (faces about 145 px
// wide, a person at a laptop camera).
#include "bench.hpp"

#include "vita_vision/face_chain.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace vita_bench {

namespace {

struct Scene {
  int sample, cx, cy;
};
constexpr Scene kScenes[] = {{3, 1154, 380}, {5, 881, 400}, {6, 1273, 484}};

std::vector<cv::Mat> load_frames(const fs::path& face_api_dir) {
  std::vector<cv::Mat> frames;
  for (const Scene& s : kScenes) {
    const auto file = face_api_dir / "demo" / ("sample" + std::to_string(s.sample) + ".jpg");
    const cv::Mat photo = cv::imread(file.string(), cv::IMREAD_COLOR);
    if (photo.empty())
      throw std::runtime_error(file.string() + ": cannot read (run npm ci in plugins/detector/face_expression)");
    const cv::Rect region = cv::Rect(s.cx - 480, s.cy - 360, 960, 720) & cv::Rect(0, 0, photo.cols, photo.rows);
    cv::Mat frame;
    cv::resize(photo(region), frame, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
    frames.push_back(frame);
  }
  return frames;
}

// Wall and thread-CPU time of `work`, in microseconds.
template <typename Work>
void timed(std::vector<double>& wall, std::vector<double>& cpu, Work&& work) {
  const double c0 = thread_cpu_us();
  const auto t0 = std::chrono::steady_clock::now();
  work();
  const auto t1 = std::chrono::steady_clock::now();
  cpu.push_back(thread_cpu_us() - c0);
  wall.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
}

}  // namespace

nlohmann::json run_face_chain(const Settings& settings) {
  const fs::path face_api = VITA_FACE_API_DIR;
  vita::vision::FaceChainOptions options;
  options.detector.backend = vita::vision::DetectorBackend::hog;
  options.expression_model_dir = face_api / "model";
  options.coachee_only = true;
  vita::vision::FaceChain chain(options);
  const auto frames = load_frames(face_api);
  std::vector<vita::msg::VideoFrame> messages;
  std::vector<cv::Mat> grays;
  for (const auto& f : frames) {
    messages.push_back(vita::vision::frame_of(f, vita::msg::PixelFormat::bgr8));
    grays.push_back(vita::vision::frame_gray(messages.back()));
  }
  // The coachee box of each frame, for the per-stage rows.
  std::vector<cv::Rect2d> boxes;
  for (std::size_t k = 0; k < grays.size(); ++k) {
    const auto& g = grays[k];
    const auto found = chain.detect(messages[k]);
    if (found.empty()) throw std::runtime_error("face chain benchmark: no face found in a benchmark frame");
    vita::vision::CoacheeTracker pick;
    boxes.push_back(found[*pick.update(found, g.size())].box);
  }
  const int warmup = settings.quick ? 2 : 10;
  const int runs = settings.quick ? 6 : 150;

  std::printf("\n== Face chain per 640x480 frame (one thread) ==\n");
  std::fflush(stdout);
  volatile double sink = 0;
  for (int i = 0; i < warmup; ++i)
    sink = sink + static_cast<double>(chain.run(messages[static_cast<std::size_t>(i) % messages.size()]).size());

  std::vector<double> detect_w, detect_c, region_w, region_c, marks_w, marks_c, expr_w, expr_c, chain_w, chain_c;
  vita::vision::FaceDetector& detector = chain.detector();
  for (int i = 0; i < runs; ++i) {
    const std::size_t k = static_cast<std::size_t>(i) % frames.size();
    const cv::Rect2d& b = boxes[k];
    timed(detect_w, detect_c, [&] { sink = sink + static_cast<double>(detector.detect(messages[k]).size()); });
    // detector.face with search_margin = 0.5: the box grown by half its size on every side.
    const cv::Rect region(cv::Rect2d(b.x - b.width / 2, b.y - b.height / 2, 2 * b.width, 2 * b.height));
    timed(region_w, region_c,
          [&] { sink = sink + static_cast<double>(detector.detect_in(messages[k], region).size()); });
    timed(marks_w, marks_c, [&] {
      const auto p = chain.landmarks(grays[k], b);
      sink = sink + vita::vision::estimate_head_pose(p, grays[k].size()).ry;
    });
    vita::vision::FaceBox box;
    box.x = b.x, box.y = b.y, box.width = b.width, box.height = b.height;
    timed(expr_w, expr_c, [&] { sink = sink + chain.expressions(messages[k], box)[1]; });
  }
  // The whole chain as on a video: each scene for a run of consecutive frames (as a still
  // camera view), tracking reset at each scene change, so the region scans follow one face.
  auto whole_chain = [&](vita::vision::FaceChain& c, int count, int scene_frames, std::vector<double>& wall,
                         std::vector<double>& cpu) {
    std::size_t seen = 0;
    for (int i = 0; i < count; ++i) {
      const std::size_t k = static_cast<std::size_t>(i / scene_frames) % frames.size();
      if (i % scene_frames == 0) c.reset_tracking();
      timed(wall, cpu, [&] { seen += c.run(messages[k]).size(); });
    }
    return seen;
  };
  const std::size_t coachee_frames = whole_chain(chain, runs, 30, chain_w, chain_c);

  // The SSD backend: whole-frame detection and the whole chain (region scans between full
  // scans cost as much as a full scan: the region is scaled to the same 512x512 input).
  vita::vision::FaceChainOptions ssd_options = options;
  ssd_options.detector.backend = vita::vision::DetectorBackend::ssd_mobilenet;
  ssd_options.detector.ssd_model_dir = face_api / "model";
  vita::vision::FaceChain ssd_chain(ssd_options);
  const int ssd_runs = settings.quick ? 3 : 30;
  std::vector<double> ssd_detect_w, ssd_detect_c, ssd_chain_w, ssd_chain_c;
  sink = sink + static_cast<double>(ssd_chain.run(messages[0]).size());  // warm-up
  for (int i = 0; i < ssd_runs; ++i) {
    const std::size_t k = static_cast<std::size_t>(i) % frames.size();
    timed(ssd_detect_w, ssd_detect_c, [&] { sink = sink + static_cast<double>(ssd_chain.detect(messages[k]).size()); });
  }
  const std::size_t ssd_coachee_frames = whole_chain(ssd_chain, ssd_runs, 10, ssd_chain_w, ssd_chain_c);

  // The tiny face backend with detector.face's defaults (the default backend): whole frames at
  // input 512 and again at 160 (close_input_size), and the tracked region (its own coachee box
  // grown by half on every side) at 160.
  vita::vision::FaceChainOptions tiny_options = options;
  tiny_options.detector.backend = vita::vision::DetectorBackend::tiny_face;
  tiny_options.detector.tiny_model_dir = face_api / "model";
  vita::vision::FaceChain tiny_chain(tiny_options);
  std::vector<cv::Rect2d> tiny_boxes;
  for (std::size_t k = 0; k < messages.size(); ++k) {
    const auto found = tiny_chain.detect(messages[k]);
    if (found.empty())
      throw std::runtime_error("face chain benchmark: the tiny face detector found no face in a frame");
    vita::vision::CoacheeTracker pick;
    tiny_boxes.push_back(found[*pick.update(found, grays[k].size())].box);
  }
  std::vector<double> tiny_detect_w, tiny_detect_c, tiny_region_w, tiny_region_c, tiny_chain_w, tiny_chain_c;
  std::vector<double> tiny_single_w, tiny_single_c;
  vita::vision::FaceDetector& tiny_detector = tiny_chain.detector();
  // What the second whole-frame scan (close_input_size) adds: the whole frame at 512 alone.
  vita::vision::DetectorOptions single_scan = tiny_options.detector;
  single_scan.tiny_close_input_size = 0;
  vita::vision::FaceDetector tiny_single(single_scan);
  for (int i = 0; i < warmup; ++i)
    sink = sink + static_cast<double>(tiny_chain.run(messages[static_cast<std::size_t>(i) % messages.size()]).size());
  for (int i = 0; i < runs; ++i) {
    const std::size_t k = static_cast<std::size_t>(i) % frames.size();
    const cv::Rect2d& b = tiny_boxes[k];
    timed(tiny_detect_w, tiny_detect_c,
          [&] { sink = sink + static_cast<double>(tiny_detector.detect(messages[k]).size()); });
    timed(tiny_single_w, tiny_single_c,
          [&] { sink = sink + static_cast<double>(tiny_single.detect(messages[k]).size()); });
    const cv::Rect region(cv::Rect2d(b.x - b.width / 2, b.y - b.height / 2, 2 * b.width, 2 * b.height));
    timed(tiny_region_w, tiny_region_c,
          [&] { sink = sink + static_cast<double>(tiny_detector.detect_around(messages[k], region).size()); });
  }
  const std::size_t tiny_coachee_frames = whole_chain(tiny_chain, runs, 30, tiny_chain_w, tiny_chain_c);
  struct Row {
    const char* key;
    const char* name;
    Stats wall, cpu;
  };
  std::vector<Row> rows = {
      {"detection", "HOG detection, whole frame", summarize(detect_w), summarize(detect_c)},
      {"detection_tracked_region", "HOG detection, tracked region", summarize(region_w), summarize(region_c)},
      {"landmarks_pose", "68 landmarks + head pose", summarize(marks_w), summarize(marks_c)},
      {"expression", "expression net on the box", summarize(expr_w), summarize(expr_c)},
      {"whole_chain", "whole chain (coachee)", summarize(chain_w), summarize(chain_c)},
      {"ssd_detection", "SSD detection, whole frame", summarize(ssd_detect_w), summarize(ssd_detect_c)},
      {"ssd_whole_chain", "whole chain with SSD (coachee)", summarize(ssd_chain_w), summarize(ssd_chain_c)},
      {"tiny_detection", "tiny face detection, whole frame", summarize(tiny_detect_w), summarize(tiny_detect_c)},
      {"tiny_detection_single_scan", "tiny face, whole frame, 512 only", summarize(tiny_single_w),
       summarize(tiny_single_c)},
      {"tiny_detection_tracked_region", "tiny face detection, region", summarize(tiny_region_w),
       summarize(tiny_region_c)},
      {"tiny_whole_chain", "whole chain with tiny face", summarize(tiny_chain_w), summarize(tiny_chain_c)},
  };
  std::printf("  %-32s %9s %9s %9s %9s %11s %11s\n", "per frame", "p50 ms", "p90 ms", "p99 ms", "max ms", "CPU p50 ms",
              "CPU mean ms");
  nlohmann::json out = {{"runs", runs}, {"frames", frames.size()}, {"width", 640}, {"height", 480}};
  for (const auto& r : rows) {
    std::printf("  %-32s %9.2f %9.2f %9.2f %9.2f %11.2f %11.2f\n", r.name, r.wall.p50 / 1e3, r.wall.p90 / 1e3,
                r.wall.p99 / 1e3, r.wall.max / 1e3, r.cpu.p50 / 1e3, r.cpu.mean / 1e3);
    out[r.key] = {{"wall", to_json(r.wall)}, {"thread_cpu", to_json(r.cpu)}};
  }
  // Frames per second from the means: one full scan in `full_scan_every` frames costs more
  // than the region scans, and the mean counts it in its share.
  auto row = [&](const char* key) -> const Row& {
    return *std::find_if(rows.begin(), rows.end(), [&](const Row& r) { return std::string(r.key) == key; });
  };
  const Row& hog_chain = row("whole_chain");
  const Row& ssd_chain_row = row("ssd_whole_chain");
  const double fps_wall = 1e6 / hog_chain.wall.mean, fps_cpu = 1e6 / hog_chain.cpu.mean;
  const double ssd_fps_wall = 1e6 / ssd_chain_row.wall.mean, ssd_fps_cpu = 1e6 / ssd_chain_row.cpu.mean;
  const Row& tiny_chain_row = row("tiny_whole_chain");
  const double tiny_fps_wall = 1e6 / tiny_chain_row.wall.mean, tiny_fps_cpu = 1e6 / tiny_chain_row.cpu.mean;
  std::printf(
      "  whole chain: %.1f frames/s from the mean wall time, %.1f per second of CPU (goal: 15); "
      "coachee measured in %zu of %d frames\n",
      fps_wall, fps_cpu, coachee_frames, runs);
  std::printf(
      "  whole chain with SSD: %.2f frames/s from the mean wall time, %.2f per second of CPU; "
      "coachee measured in %zu of %d frames\n",
      ssd_fps_wall, ssd_fps_cpu, ssd_coachee_frames, ssd_runs);
  std::printf(
      "  whole chain with tiny face (the default): %.1f frames/s from the mean wall time, %.1f per second of "
      "CPU (goal: 15); coachee measured in %zu of %d frames\n",
      tiny_fps_wall, tiny_fps_cpu, tiny_coachee_frames, runs);
  // Ratios within this run, which a busy machine slows alike.
  std::printf("  whole chain, mean CPU time over the tiny face chain's: HOG %.2f, SSD %.2f\n",
              hog_chain.cpu.mean / tiny_chain_row.cpu.mean, ssd_chain_row.cpu.mean / tiny_chain_row.cpu.mean);
  std::fflush(stdout);
  out["whole_chain_fps_wall"] = fps_wall;
  out["whole_chain_fps_cpu"] = fps_cpu;
  out["coachee_frames"] = coachee_frames;
  out["ssd_runs"] = ssd_runs;
  out["ssd_whole_chain_fps_wall"] = ssd_fps_wall;
  out["ssd_whole_chain_fps_cpu"] = ssd_fps_cpu;
  out["ssd_coachee_frames"] = ssd_coachee_frames;
  out["tiny_whole_chain_fps_wall"] = tiny_fps_wall;
  out["tiny_whole_chain_fps_cpu"] = tiny_fps_cpu;
  out["tiny_coachee_frames"] = tiny_coachee_frames;
  return out;
}

}  // namespace vita_bench
