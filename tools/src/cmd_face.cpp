// `vita face`: the face chain (detection, landmarks and head pose, expressions, valence and
// arousal) on photos or a video, by the plugins a pipeline runs: sensor.image_sequence (or
// sensor.camera for a video) -> detector.face -> detector.face_landmarks ->
// detector.face_expression, in a generated pipeline whose utility.recorder keeps every face's
// box, landmarks and expressions; what it prints is read from there, so it is what a pipeline
// publishes.
#include "common.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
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

// detector.face_expression's seven outputs, in the order they are printed.
constexpr std::array<const char*, 7> kExpressionLabels = {"neutral", "happy",     "sad",      "angry",
                                                          "fearful", "disgusted", "surprised"};
using Expressions = std::array<double, kExpressionLabels.size()>;

constexpr double kDegrees = 180.0 / 3.14159265358979323846;

// One face as the recorder kept it: detector.face's box event, detector.face_landmarks' box
// event and features, and detector.face_expression's features, which each node publishes per
// box in the order the boxes came.
struct Face {
  json box;  // {x, y, width, height}
  double confidence = 0, score = 0;
  bool coachee = false;
  int landmarks = 0;
  double rx = 0, ry = 0, rz = 0;  // head pose, radians
  Expressions expressions{};
  double valence = 0, arousal = 0;
};

struct Frame {
  int width = 0, height = 0;
  std::vector<Face> faces;
};

// The frames of a record, in order, each with its faces.
class Record {
 public:
  explicit Record(const fs::path& file) {
    std::ifstream in(file);
    std::map<long long, std::size_t> frame_of_seq;
    std::vector<json> boxes, measured, landmarks, expressions;
    for (std::string line; std::getline(in, line);) {
      json r = json::parse(line);
      const std::string source = r.value("source", "");
      if (source == "images/frames") {
        frame_of_seq[r["seq"].get<long long>()] = frames_.size();
        frames_.push_back({r["body"].value("width", 0), r["body"].value("height", 0), {}});
      } else if (source == "images/source") {
        own_fps_ = r["body"]["data"].value("own_fps", 0.0);
      } else if (source == "faces/faces") {
        boxes.push_back(std::move(r["body"]));
      } else if (source == "landmarks/faces") {
        measured.push_back(std::move(r["body"]));
      } else if (source == "landmarks/landmarks") {
        landmarks.push_back(std::move(r["body"]["values"]));
      } else if (source == "expressions/expressions") {
        expressions.push_back(std::move(r["body"]["values"]));
      }
    }
    // Every box is measured and analysed (min_face_pixels 1), so the four lists pair up.
    if (measured.size() != boxes.size() || landmarks.size() != boxes.size() || expressions.size() != boxes.size())
      throw std::runtime_error("the pipeline measured " + std::to_string(landmarks.size()) + " and analysed " +
                               std::to_string(expressions.size()) + " of " + std::to_string(boxes.size()) +
                               " face box(es)");
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const json& d = boxes[i]["data"];
      const auto frame = frame_of_seq.find(d.value("frame_seq", -1LL));
      if (frame == frame_of_seq.end()) throw std::runtime_error("a face box of a frame that was not recorded");
      Face f;
      f.box = {{"x", d.value("x", 0.0)},
               {"y", d.value("y", 0.0)},
               {"width", d.value("width", 0.0)},
               {"height", d.value("height", 0.0)}};
      f.confidence = boxes[i].value("probability", 0.0);
      f.score = d.value("score", 0.0);
      f.coachee = d.value("coachee", false);
      f.landmarks = measured[i]["data"].value("landmarks", 0);
      f.rx = landmarks[i].value("pose_Rx", 0.0);
      f.ry = landmarks[i].value("pose_Ry", 0.0);
      f.rz = landmarks[i].value("pose_Rz", 0.0);
      for (std::size_t k = 0; k < kExpressionLabels.size(); ++k)
        f.expressions[k] = expressions[i].value(kExpressionLabels[k], 0.0);
      f.valence = expressions[i].value("valence", 0.0);
      f.arousal = expressions[i].value("arousal", 0.0);
      frames_[frame->second].faces.push_back(std::move(f));
    }
  }
  const std::vector<Frame>& frames() const { return frames_; }
  // A video's own frame rate, from sensor.camera's `opened` event; 0 for images.
  double own_fps() const { return own_fps_; }

 private:
  std::vector<Frame> frames_;
  double own_fps_ = 0;
};

json expressions_json(const Expressions& p) {
  json out = json::object();
  for (std::size_t k = 0; k < p.size(); ++k) out[kExpressionLabels[k]] = p[k];
  return out;
}

json face_json(const Face& f) {
  return {{"box", f.box},
          {"confidence", f.confidence},
          {"score", f.score},
          {"coachee", f.coachee},
          {"landmarks", f.landmarks},
          {"pose", {{"pose_Rx", f.rx}, {"pose_Ry", f.ry}, {"pose_Rz", f.rz}}},
          {"expressions", expressions_json(f.expressions)},
          {"valence", f.valence},
          {"arousal", f.arousal}};
}

std::string top_expression(const Expressions& p) {
  std::size_t best = 0;
  for (std::size_t k = 1; k < p.size(); ++k)
    if (p[k] > p[best]) best = k;
  char text[48];
  std::snprintf(text, sizeof text, "%s %.2f", kExpressionLabels[best], p[best]);
  return text;
}

void print_image_text(const std::string& file, const Frame& image) {
  const auto& faces = image.faces;
  std::cout << file << ": " << image.width << "x" << image.height << ", " << faces.size() << " face(s)\n";
  for (std::size_t i = 0; i < faces.size(); ++i) {
    const auto& f = faces[i];
    const auto& b = f.box;
    std::printf("  face %zu%s: box %.0f,%.0f %.0fx%.0f  confidence %.3f  landmarks %d  valence %+.3f  arousal %+.3f\n",
                i + 1, f.coachee ? " (coachee)" : "", b["x"].get<double>(), b["y"].get<double>(),
                b["width"].get<double>(), b["height"].get<double>(), f.confidence, f.landmarks, f.valence, f.arousal);
    std::printf("    ");
    for (std::size_t k = 0; k < f.expressions.size(); ++k)
      std::printf("%s%s %.3f", k ? "  " : "", kExpressionLabels[k], f.expressions[k]);
    std::printf("\n    pose yaw %+.1f pitch %+.1f roll %+.1f deg\n", f.ry * kDegrees, f.rx * kDegrees, f.rz * kDegrees);
  }
  std::fflush(stdout);
}

// One second of video: sums over its frames.
struct SecondSummary {
  long second = 0;
  int frames = 0, coachee_frames = 0, faces = 0;
  Expressions expressions{};
  double valence = 0, arousal = 0, yaw = 0, pitch = 0, roll = 0;

  void add(const std::vector<Face>& found) {
    ++frames;
    faces += static_cast<int>(found.size());
    for (const auto& f : found) {
      if (!f.coachee) continue;
      ++coachee_frames;
      for (std::size_t k = 0; k < expressions.size(); ++k) expressions[k] += f.expressions[k];
      valence += f.valence;
      arousal += f.arousal;
      yaw += f.ry * kDegrees;
      pitch += f.rx * kDegrees;
      roll += f.rz * kDegrees;
    }
  }

  void print(bool as_json) const {
    const double n = coachee_frames > 0 ? coachee_frames : 1;
    Expressions mean{};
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
      std::printf(
          "%5lds  frames %3d  coachee %3d  faces/frame %.2f  valence %+.3f  arousal %+.3f  %s  "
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

bool parse_number(const std::string& text, double& out) {
  try {
    std::size_t used = 0;
    out = std::stod(text, &used);
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}

// The `params = { ... }` of one node, from the options given (the rest keep the plugin's defaults).
struct Params {
  std::string text;
  void add(const std::string& key, const std::string& toml_value) {
    text += (text.empty() ? "" : ", ") + key + " = " + toml_value;
  }
  std::string line() const { return text.empty() ? "" : "params = { " + text + " }\n"; }
};

std::string number_text(double v) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", v);
  std::string s = text;
  // TOML tells integers from floats by the point: these parameters are numbers.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

struct Options {
  Params detector, landmarks, expressions;
};

// The chain after the source node "images" (sensor.image_sequence or sensor.camera), every
// face box on to landmarks and expressions (not only the coachee's, as a session wires it),
// and the recorder. Queues block, so no frame or box is dropped however slow a stage is; the
// frames' queues are short, so the source waits for the chain rather than decoding a whole
// video ahead of it (the landmarks' and expressions' frame_buffer of 32 holds more than 8).
// The source asks the pipeline to stop at its end, and the chain then works off what is
// queued: the stop deadline is the longest there is, for a slow first model load.
// A source node that has `source` events (sensor.camera) sets `source_events`: the record
// keeps them too.
std::string pipeline(const std::string& source_node, bool source_events, const Options& o, const fs::path& record) {
  Params landmarks = o.landmarks, expressions = o.expressions;
  // Every box measured and analysed however small, as the chain in `vita face` always did.
  landmarks.add("min_face_pixels", "1");
  expressions.add("min_face_pixels", "1");
  expressions.add("smoothing_s", "0.0");
  auto input = [](const std::string& topic, int queue) {
    return "{ from = \"" + topic + "\", queue = " + std::to_string(queue) + ", policy = \"block\" }";
  };
  const std::string frames = input("images/frames", 8);
  return "[pipeline]\nname = \"face\"\nlog_level = \"warn\"\nstop_deadline_ms = 600000\n\n" + source_node +
         "[[node]]\nid = \"faces\"\nplugin = \"detector.face\"\n" + o.detector.line() +
         "inputs = { frames = " + frames +
         " }\n\n"
         "[[node]]\nid = \"landmarks\"\nplugin = \"detector.face_landmarks\"\n" +
         landmarks.line() + "inputs = { frames = " + frames + ", faces = " + input("faces/faces", 10000) +
         " }\n\n"
         "[[node]]\nid = \"expressions\"\nplugin = \"detector.face_expression\"\n" +
         expressions.line() + "inputs = { frames = " + frames + ", faces = " + input("landmarks/faces", 10000) +
         " }\n\n"
         "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = " +
         toml_string(record.string()) + " }\ninputs = { in = [" + frames + ", " + input("faces/faces", 10000) + ", " +
         input("landmarks/faces", 10000) + ", " + input("landmarks/landmarks", 10000) + ", " +
         input("expressions/expressions", 10000) + (source_events ? ", " + input("images/source", 8) : "") + "] }\n";
}

// What one run of the pipeline came to.
enum class Ran { ok, unreadable, failed };

// Runs the pipeline of `source_node` and reads its record. The source refusing its file or
// failing on it (it cannot be decoded) is `unreadable`, said by the caller; any other error
// (a model file, a plugin not found) is said here, as `vita face: WHAT`.
Ran run_chain(const std::string& source_node, bool source_events, const Options& o, std::optional<Record>& record,
              int& code) {
  const ScratchDir scratch("vita-face");
  const fs::path record_file = scratch.path / "faces.jsonl";
  const fs::path file = scratch.path / "face.toml";
  std::ofstream(file) << pipeline(source_node, source_events, o, record_file);
  Checked c = check(file, {});
  if (!c.ok()) {
    for (const auto& d : c.all_errors()) std::cerr << "vita face: " << d.message << "\n";
    code = kInvalid;
    return Ran::failed;
  }
  bool source_failed = false;
  code =
      run_checked_pipeline(std::move(c), "vita face",
                           [&](const core::Runtime& runtime, core::RunOutcome outcome, const std::string& start_error) {
                             std::optional<int> judged;
                             if (!start_error.empty()) {
                               // The runtime names the node whose configure refused.
                               if (start_error.rfind("node 'images' ", 0) == 0)
                                 source_failed = true, judged = kUnreadable;
                               return judged;
                             }
                             if (outcome == core::RunOutcome::stop_requested) judged = kOk;  // the source's end
                             for (const auto& n : runtime.node_states())
                               if (n.failed && n.id == "images") source_failed = true, judged = kUnreadable;
                             return judged;
                           });
  if (source_failed) return Ran::unreadable;
  if (code != kOk) return Ran::failed;
  record.emplace(record_file);
  return Ran::ok;
}

int run_video(const Options& o, const std::string& file, bool as_json) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    std::cerr << "vita face: " << file << ": no such file\n";
    return kUnreadable;
  }
  // sensor.camera plays the file as fast as the chain goes; its `opened` event gives the
  // file's own frame rate, which sets the seconds below.
  const std::string source = "[[node]]\nid = \"images\"\nplugin = \"sensor.camera\"\nparams = { file = " +
                             toml_string(fs::absolute(file).string()) + ", fps = 1000.0, stop_at_end = true }\n\n";
  std::optional<Record> record;
  int code = kOk;
  switch (run_chain(source, true, o, record, code)) {
    case Ran::failed: return code;
    case Ran::unreadable:
      std::cerr << "vita face: " << file << ": the video has no frame that could be decoded\n";
      return kUnreadable;
    case Ran::ok: break;
  }
  std::optional<SecondSummary> current;
  long frame_index = 0;
  const double fps = record->own_fps();
  if (!(fps > 0) && !record->frames().empty()) {
    std::cerr << "vita face: " << file << ": sensor.camera did not say the video's frame rate\n";
    return kInvalid;
  }
  for (const auto& frame : record->frames()) {
    // Video time from the frame count: container time stamps are not always filled in.
    const long second = static_cast<long>(std::floor(static_cast<double>(frame_index++) / fps));
    if (current && current->second != second) {
      current->print(as_json);
      current.reset();
    }
    if (!current) {
      current.emplace();
      current->second = second;
    }
    current->add(frame.faces);
  }
  if (frame_index == 0) {
    std::cerr << "vita face: " << file << ": the video has no frame that could be decoded\n";
    return kUnreadable;
  }
  if (current) current->print(as_json);
  return kOk;
}

std::string quoted(const std::optional<std::string>& v) { return v ? "'" + *v + "'" : std::string("nothing"); }

int cmd_face(const Args& args) {
  std::vector<std::string> images;
  std::string video;
  bool as_json = false;
  Options o;
  std::string backend = "tiny_face";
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
        return usage_error("--upsample needs 0, 1 or 2, got " + quoted(v), kFaceHelp);
      o.detector.add("upsample", std::to_string(n));
    } else if (a == "--detector") {
      auto v = value();
      if (!v || (*v != "hog" && *v != "ssd_mobilenet" && *v != "tiny_face"))
        return usage_error("--detector needs hog, ssd_mobilenet or tiny_face, got " + quoted(v), kFaceHelp);
      backend = *v;
    } else if (a == "--input-size" || a == "--close-input-size") {
      // The tiny detector's input sides: multiples of 32; the second scan's may be 0 (none).
      const bool close = a == "--close-input-size";
      auto v = value();
      long long n = -1;
      if (!v || !parse_int(*v, n) || n < (close ? 0 : 32) || n > 2048 || n % 32 != 0)
        return usage_error(
            a + (close ? " needs 0 or a multiple of 32 up to 2048" : " needs a multiple of 32 from 32 to 2048") +
                ", got " + quoted(v),
            kFaceHelp);
      o.detector.add(close ? "close_input_size" : "input_size", std::to_string(n));
    } else if (a == "--score-threshold") {
      auto v = value();
      double t = -1;
      if (!v || !parse_number(*v, t) || !(t > 0 && t < 1))
        return usage_error("--score-threshold needs a number between 0 and 1, got " + quoted(v), kFaceHelp);
      o.detector.add("score_threshold", number_text(t));
    } else if (a == "--min-confidence") {
      auto v = value();
      double c = -1;
      if (!v || !parse_number(*v, c) || !(c > 0 && c < 1))
        return usage_error("--min-confidence needs a number between 0 and 1, got " + quoted(v), kFaceHelp);
      o.detector.add("min_confidence", number_text(c));
    } else if (a == "--ssd-model") {
      auto v = value();
      if (!v) return usage_error("--ssd-model needs a folder", kFaceHelp);
      o.detector.add("model_dir", toml_string(fs::absolute(*v).string()));
    } else if (a == "--threshold") {
      auto v = value();
      double t = 0;
      if (!v || !parse_number(*v, t)) return usage_error("--threshold needs a number, got " + quoted(v), kFaceHelp);
      o.detector.add("threshold", number_text(t));
    } else if (a == "--landmarks-model") {
      auto v = value();
      if (!v) return usage_error("--landmarks-model needs a file", kFaceHelp);
      o.landmarks.add("model", toml_string(fs::absolute(*v).string()));
    } else if (a == "--expression-model") {
      auto v = value();
      if (!v) return usage_error("--expression-model needs a folder", kFaceHelp);
      o.expressions.add("model_dir", toml_string(fs::absolute(*v).string()));
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kFaceHelp);
    } else {
      images.push_back(a);
    }
  }
  if (images.empty() && video.empty()) return usage_error("vita face needs IMAGE... or --video FILE", kFaceHelp);
  if (!images.empty() && !video.empty()) return usage_error("give images or --video, not both", kFaceHelp);
  o.detector.add("backend", toml_string(backend));

  if (!video.empty()) return run_video(o, video, as_json);

  int status = kOk;
  for (const auto& file : images) {
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) {
      std::cerr << "vita face: " << file << ": no such file\n";
      status = kUnreadable;
      continue;
    }
    // Each photo is its own scene, so its own run: the coachee is chosen afresh, not tracked
    // from the last one.
    const std::string source = "[[node]]\nid = \"images\"\nplugin = \"sensor.image_sequence\"\nparams = { files = [" +
                               toml_string(fs::absolute(file).string()) + "], fps = 1000.0, stop_at_end = true }\n\n";
    std::optional<Record> record;
    int code = kOk;
    const Ran ran = run_chain(source, false, o, record, code);
    if (ran == Ran::failed) return code;
    if (ran == Ran::unreadable || record->frames().size() != 1) {
      std::cerr << "vita face: " << file << ": not an image OpenCV can decode\n";
      status = kUnreadable;
      continue;
    }
    const Frame& image = record->frames().front();
    if (as_json) {
      json line = {{"file", file}, {"width", image.width}, {"height", image.height}, {"faces", json::array()}};
      for (const auto& f : image.faces) line["faces"].push_back(face_json(f));
      std::cout << line.dump() << "\n" << std::flush;
    } else {
      print_image_text(file, image);
    }
  }
  return status;
}

const CommandRegistration registration({"face", "vita face IMAGE... [--json] | vita face --video FILE", kFaceHelp,
                                        &cmd_face, true});

}  // namespace
}  // namespace vita::cli
