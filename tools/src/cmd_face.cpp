// `vita face`: the face chain (detection, landmarks and head pose, expressions, valence and
// arousal) on photos or a video, in process, with the same library code the vision plugins run
// (vita_vision's FaceChain), so what it prints is what a pipeline would publish.
#include "common.hpp"

#include "vita_vision/face_chain.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>

namespace vita::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* kFaceHelp = R"(vita face IMAGE... [--json] [options]
vita face --video FILE [--json] [options]

Finds every face in each image with detector.face's detector (face-api's tiny face
detector, or dlib's HOG frontal face detector with --detector hog, or face-api's SSD
MobileNet v1 with --detector ssd_mobilenet), fits dlib's 68 landmarks (from the box
calibrated for that detector, as detector.face_landmarks does) and the head pose, and runs
face-api's expression network on the face box:
per face, the box (pixels), the detector's confidence, the number of landmarks, the seven
expression probabilities (neutral happy sad angry fearful disgusted surprised), and
valence and arousal on the circumplex (detector.face_expression's README). The coachee is
the face detector.face would choose: the largest, most central one.

With --video FILE: every frame of the video, with the coachee tracked across frames as
detector.face tracks it; one summary per second of video time: frames, frames with the
coachee, faces per frame, and the coachee's mean expression probabilities, valence,
arousal and head pose (yaw = pose_Ry, pitch = pose_Rx, roll = pose_Rz, degrees).

Options:
  --json                one JSON object per image (or per second of video) on stdout
  --detector B          tiny_face (default, detector.face's default): face-api's tiny face
                        detector, which finds frontal, turned and bowed faces, the fastest;
                        hog: dlib's HOG detector, frontal faces only; ssd_mobilenet:
                        face-api's SSD MobileNet v1, turned and bowed faces too, at several
                        times the tiny detector's cost (detector.face's README: the choice)
  --min-confidence C    hog, ssd_mobilenet: faces below this confidence are dropped (default
                        0.5, detector.face's)
  --ssd-model D         folder of face-api's ssd_mobilenetv1_model files, or with tiny_face
                        its tiny_face_detector_model files (default: the copy beside the plugins)
  --input-size N        tiny_face: the network's input side, a multiple of 32 (default 512,
                        detector.face's input_size)
  --close-input-size N  tiny_face: the second scan's input side for faces too large for N
                        above, a multiple of 32, 0: none (default 160, detector.face's
                        close_input_size)
  --score-threshold T   tiny_face: faces scoring at or below T are dropped (default 0.3,
                        detector.face's score_threshold)
  --upsample N          hog: 0, 1 or 2 image doublings before detection (default 0: faces
                        from about 80 px; 1: from 40 px)
  --threshold T         hog: detector SVM margin (default 0.2, detector.face's default)
  --landmarks-model F   dlib shape predictor (default /usr/share/dlib/shape_predictor_68_face_landmarks.dat)
  --expression-model D  folder of face-api's face_expression_model files (default: the
                        copy beside the plugins)

Exit codes:
  0  every image (or the video) was read; finding no face is not an error
  1  a model file is missing or unreadable
  2  wrong command-line usage
  3  an image or the video could not be read (each one named on stderr; the other images
     are still processed)
)";

constexpr int kUnreadable = 3;

fs::path self_directory() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

json box_json(const cv::Rect2d& b) {
  return {{"x", b.x}, {"y", b.y}, {"width", b.width}, {"height", b.height}};
}

json expressions_json(const vita_face::Expressions& p) {
  json out = json::object();
  for (std::size_t k = 0; k < p.size(); ++k) out[std::string(vita_face::kExpressionLabels[k])] = p[k];
  return out;
}

constexpr double kDegrees = 180.0 / 3.14159265358979323846;

json face_json(const vita_vision::FaceResult& f) {
  return {{"box", box_json(f.detection.box)},
          {"confidence", f.detection.confidence},
          {"score", f.detection.score},
          {"coachee", f.coachee},
          {"landmarks", vita_vision::kLandmarkCount},
          {"pose", {{"pose_Rx", f.pose.rx}, {"pose_Ry", f.pose.ry}, {"pose_Rz", f.pose.rz}}},
          {"expressions", expressions_json(f.expressions)},
          {"valence", f.affect.valence},
          {"arousal", f.affect.arousal}};
}

std::string top_expression(const vita_face::Expressions& p) {
  std::size_t best = 0;
  for (std::size_t k = 1; k < p.size(); ++k)
    if (p[k] > p[best]) best = k;
  char text[48];
  std::snprintf(text, sizeof text, "%s %.2f", std::string(vita_face::kExpressionLabels[best]).c_str(), p[best]);
  return text;
}

void print_image_text(const std::string& file, const cv::Mat& image, const std::vector<vita_vision::FaceResult>& faces) {
  std::cout << file << ": " << image.cols << "x" << image.rows << ", " << faces.size() << " face(s)\n";
  for (std::size_t i = 0; i < faces.size(); ++i) {
    const auto& f = faces[i];
    const auto& b = f.detection.box;
    std::printf("  face %zu%s: box %.0f,%.0f %.0fx%.0f  confidence %.3f  landmarks %d  valence %+.3f  arousal %+.3f\n",
                i + 1, f.coachee ? " (coachee)" : "", b.x, b.y, b.width, b.height, f.detection.confidence,
                vita_vision::kLandmarkCount, f.affect.valence, f.affect.arousal);
    std::printf("    ");
    for (std::size_t k = 0; k < f.expressions.size(); ++k)
      std::printf("%s%s %.3f", k ? "  " : "", std::string(vita_face::kExpressionLabels[k]).c_str(), f.expressions[k]);
    std::printf("\n    pose yaw %+.1f pitch %+.1f roll %+.1f deg\n", f.pose.ry * kDegrees, f.pose.rx * kDegrees,
                f.pose.rz * kDegrees);
  }
  std::fflush(stdout);
}

// One second of video: sums over its frames.
struct SecondSummary {
  long second = 0;
  int frames = 0, coachee_frames = 0, faces = 0;
  vita_face::Expressions expressions{};
  double valence = 0, arousal = 0, yaw = 0, pitch = 0, roll = 0;

  void add(const std::vector<vita_vision::FaceResult>& found) {
    ++frames;
    faces += static_cast<int>(found.size());
    for (const auto& f : found) {
      if (!f.coachee) continue;
      ++coachee_frames;
      for (std::size_t k = 0; k < expressions.size(); ++k) expressions[k] += f.expressions[k];
      valence += f.affect.valence;
      arousal += f.affect.arousal;
      yaw += f.pose.ry * kDegrees;
      pitch += f.pose.rx * kDegrees;
      roll += f.pose.rz * kDegrees;
    }
  }

  void print(bool as_json) const {
    const double n = coachee_frames > 0 ? coachee_frames : 1;
    vita_face::Expressions mean{};
    for (std::size_t k = 0; k < mean.size(); ++k) mean[k] = expressions[k] / n;
    if (as_json) {
      json line = {{"second", second},
                   {"frames", frames},
                   {"coachee_frames", coachee_frames},
                   {"faces_per_frame", frames > 0 ? static_cast<double>(faces) / frames : 0.0}};
      if (coachee_frames > 0) {
        line["expressions"] = expressions_json(mean);
        line["valence"] = valence / n;
        line["arousal"] = arousal / n;
        line["pose_deg"] = {{"yaw", yaw / n}, {"pitch", pitch / n}, {"roll", roll / n}};
      }
      std::cout << line.dump() << "\n";
    } else if (coachee_frames > 0) {
      std::printf("%5lds  frames %3d  coachee %3d  faces/frame %.2f  valence %+.3f  arousal %+.3f  %s  "
                  "yaw %+.1f pitch %+.1f roll %+.1f\n",
                  second, frames, coachee_frames, static_cast<double>(faces) / frames, valence / n, arousal / n,
                  top_expression(mean).c_str(), yaw / n, pitch / n, roll / n);
    } else {
      std::printf("%5lds  frames %3d  coachee   0  faces/frame %.2f  (no coachee)\n", second, frames,
                  frames > 0 ? static_cast<double>(faces) / frames : 0.0);
    }
    std::fflush(stdout);
  }
};

int run_video(vita_vision::FaceChain& chain, const std::string& file, bool as_json) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    std::cerr << "vita face: " << file << ": no such file\n";
    return kUnreadable;
  }
  cv::VideoCapture capture(file, cv::CAP_FFMPEG);
  if (!capture.isOpened()) {
    std::cerr << "vita face: " << file << ": cannot be opened as a video\n";
    return kUnreadable;
  }
  double fps = capture.get(cv::CAP_PROP_FPS);
  if (!(fps > 0 && fps <= 1000)) fps = 25.0;
  std::optional<SecondSummary> current;
  long frame_index = 0;
  for (cv::Mat image; capture.read(image) && !image.empty(); ++frame_index) {
    // Video time from the frame count: container time stamps are not always filled in.
    const long second = static_cast<long>(std::floor(static_cast<double>(frame_index) / fps));
    if (current && current->second != second) {
      current->print(as_json);
      current.reset();
    }
    if (!current) {
      current.emplace();
      current->second = second;
    }
    if (image.channels() != 3) continue;
    current->add(chain.run(vita_vision::frame_of(image, vita::msg::PixelFormat::bgr8)));
  }
  if (frame_index == 0) {
    std::cerr << "vita face: " << file << ": the video has no frame that could be decoded\n";
    return kUnreadable;
  }
  if (current) current->print(as_json);
  return kOk;
}

bool parse_number(const std::string& text, double& out) {
  try {
    std::size_t used = 0;
    out = std::stod(text, &used);
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}

int cmd_face(const Args& args) {
  std::vector<std::string> images;
  std::string video;
  bool as_json = false;
  vita_vision::FaceChainOptions options;
  fs::path expression_dir, ssd_dir;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    // The option's value, the next argument; none when the option is last.
    auto value = [&]() -> std::optional<std::string> {
      if (i + 1 >= args.size()) return std::nullopt;
      return args[++i];
    };
    if (a == "--json") {
      as_json = true;
    } else if (a == "--video") {
      auto v = value();
      if (!v) return usage_error("--video needs a file", kFaceHelp);
      video = *v;
    } else if (a == "--upsample") {
      auto v = value();
      long long n = -1;
      if (!v || !parse_int(*v, n) || n < 0 || n > 2)
        return usage_error("--upsample needs 0, 1 or 2, got " + (v ? "'" + *v + "'" : std::string("nothing")), kFaceHelp);
      options.detector.upsample = static_cast<int>(n);
    } else if (a == "--detector") {
      auto v = value();
      if (!v || (*v != "hog" && *v != "ssd_mobilenet" && *v != "tiny_face"))
        return usage_error("--detector needs hog, ssd_mobilenet or tiny_face, got " +
                               (v ? "'" + *v + "'" : std::string("nothing")),
                           kFaceHelp);
      options.detector.backend = vita_vision::parse_detector_backend(*v);
    } else if (a == "--input-size" || a == "--close-input-size") {
      // The tiny detector's input sides: multiples of 32; the second scan's may be 0 (none).
      const bool close = a == "--close-input-size";
      auto v = value();
      long long n = -1;
      if (!v || !parse_int(*v, n) || n < (close ? 0 : 32) || n > 2048 || n % 32 != 0)
        return usage_error(a + (close ? " needs 0 or a multiple of 32 up to 2048" : " needs a multiple of 32 from 32 to 2048") +
                               ", got " + (v ? "'" + *v + "'" : std::string("nothing")),
                           kFaceHelp);
      (close ? options.detector.tiny_close_input_size : options.detector.tiny_input_size) = static_cast<int>(n);
    } else if (a == "--score-threshold") {
      auto v = value();
      double t = -1;
      if (!v || !parse_number(*v, t) || !(t > 0 && t < 1))
        return usage_error("--score-threshold needs a number between 0 and 1, got " +
                               (v ? "'" + *v + "'" : std::string("nothing")),
                           kFaceHelp);
      options.detector.tiny_score_threshold = t;
    } else if (a == "--min-confidence") {
      auto v = value();
      double c = -1;
      if (!v || !parse_number(*v, c) || !(c > 0 && c < 1))
        return usage_error("--min-confidence needs a number between 0 and 1, got " +
                               (v ? "'" + *v + "'" : std::string("nothing")),
                           kFaceHelp);
      options.detector.min_confidence = c;
    } else if (a == "--ssd-model") {
      auto v = value();
      if (!v) return usage_error("--ssd-model needs a folder", kFaceHelp);
      ssd_dir = *v;
    } else if (a == "--threshold") {
      auto v = value();
      double t = 0;
      if (!v || !parse_number(*v, t))
        return usage_error("--threshold needs a number, got " + (v ? "'" + *v + "'" : std::string("nothing")), kFaceHelp);
      options.detector.threshold = t;
    } else if (a == "--landmarks-model") {
      auto v = value();
      if (!v) return usage_error("--landmarks-model needs a file", kFaceHelp);
      options.shape_model = *v;
    } else if (a == "--expression-model") {
      auto v = value();
      if (!v) return usage_error("--expression-model needs a folder", kFaceHelp);
      expression_dir = *v;
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kFaceHelp);
    } else {
      images.push_back(a);
    }
  }
  if (images.empty() && video.empty()) return usage_error("vita face needs IMAGE... or --video FILE", kFaceHelp);
  if (!images.empty() && !video.empty()) return usage_error("give images or --video, not both", kFaceHelp);

  std::optional<vita_vision::FaceChain> chain;
  try {
    if (options.detector.backend == vita_vision::DetectorBackend::ssd_mobilenet)
      options.detector.ssd_model_dir = vita_vision::find_face_api_model(
          ssd_dir, {self_directory() / "../lib/vita/plugins/detector.face", fs::path(VITA_FACE_SSD_MODEL_FALLBACK)},
          vita_vision::kSsdModelManifest);
    if (options.detector.backend == vita_vision::DetectorBackend::tiny_face)
      options.detector.tiny_model_dir = vita_vision::find_face_api_model(
          ssd_dir, {self_directory() / "../lib/vita/plugins/detector.face", fs::path(VITA_FACE_SSD_MODEL_FALLBACK)},
          vita_vision::kTinyFaceModelManifest);
    options.expression_model_dir = vita_vision::find_expression_model(
        expression_dir, {self_directory() / "../lib/vita/plugins/detector.face_expression",
                         fs::path(VITA_FACE_EXPRESSION_MODEL_FALLBACK)});
    chain.emplace(options);
  } catch (const std::exception& e) {
    std::cerr << "vita face: " << e.what() << "\n";
    return kInvalid;
  }

  if (!video.empty()) return run_video(*chain, video, as_json);

  int status = kOk;
  for (const auto& file : images) {
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) {
      std::cerr << "vita face: " << file << ": no such file\n";
      status = kUnreadable;
      continue;
    }
    const cv::Mat image = cv::imread(file, cv::IMREAD_COLOR);
    if (image.empty()) {
      std::cerr << "vita face: " << file << ": not an image OpenCV can decode\n";
      status = kUnreadable;
      continue;
    }
    // Each photo is its own scene: the coachee is chosen afresh, not tracked from the last one.
    vita_vision::FaceChain& c = *chain;
    c.reset_tracking();
    const auto faces = c.run(vita_vision::frame_of(image, vita::msg::PixelFormat::bgr8));
    if (as_json) {
      json line = {{"file", file}, {"width", image.cols}, {"height", image.rows}, {"faces", json::array()}};
      for (const auto& f : faces) line["faces"].push_back(face_json(f));
      std::cout << line.dump() << "\n" << std::flush;
    } else {
      print_image_text(file, image, faces);
    }
  }
  return status;
}

const CommandRegistration registration({"face", "vita face IMAGE... [--json] | vita face --video FILE", kFaceHelp,
                                        &cmd_face});

}  // namespace
}  // namespace vita::cli
