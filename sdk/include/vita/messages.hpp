// Typed views of what flows in VITA. Each type converts to and from the generic Message;
// its `type_name` is what contracts write on ports. The field names below are the wire
// names inside "body" (documented in docs/messages.md for other-language nodes).
#pragma once

#include <vita/message.hpp>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace vita::msg {

// Interleaved float32 samples in [-1, 1]. Wire: {rate, channels, frames, format:"f32le",
// samples:{blob:0}}.
struct AudioChunk {
  static constexpr const char* type_name = "audio";
  Header header;
  int rate = 16000;
  int channels = 1;
  std::vector<float> samples;

  std::size_t frames() const { return channels > 0 ? samples.size() / channels : 0; }
  Message to_message() const;
  static AudioChunk from_message(const Message& m);
};

enum class PixelFormat { gray8, rgb8, bgr8, rgba8, bgra8 };
std::string_view to_string(PixelFormat f);
int bytes_per_pixel(PixelFormat f);

// Wire: {width, height, stride, format, pixels:{blob:0}}. The pixels stay in a Blob so a
// frame crosses inproc without a copy.
struct VideoFrame {
  static constexpr const char* type_name = "video";
  Header header;
  int width = 0;
  int height = 0;
  int stride = 0;  // bytes per row
  PixelFormat format = PixelFormat::bgr8;
  Blob pixels;

  Message to_message() const;
  static VideoFrame from_message(const Message& m);
};

// Text or a transcript. Wire: {text, confidence, final, lang, start_ns, end_ns}.
struct Text {
  static constexpr const char* type_name = "text";
  Header header;
  std::string text;
  double confidence = 1.0;
  bool is_final = true;
  std::string language;
  std::int64_t start_ns = 0;  // span of the speech it transcribes, 0 if unknown
  std::int64_t end_ns = 0;

  Message to_message() const;
  static Text from_message(const Message& m);
};

// A named feature vector. Wire: {names:[...], values:{blob:0} float64, frame_ns}.
struct FeatureVector {
  static constexpr const char* type_name = "features";
  Header header;
  std::vector<std::string> names;
  Eigen::VectorXd values;

  Message to_message() const;
  static FeatureVector from_message(const Message& m);
};

// A detection or prediction. Wire: {label, probability, data}.
struct Event {
  static constexpr const char* type_name = "event";
  Header header;
  std::string label;
  double probability = 1.0;
  nlohmann::json data = nlohmann::json::object();

  Message to_message() const;
  static Event from_message(const Message& m);
};

// The policy's choice. Wire: {action, index, q_values, forced, reason}.
struct DialogueAction {
  static constexpr const char* type_name = "action";
  Header header;
  std::string action;  // summarise | follow_up | new_episode | repair | ...
  int index = -1;
  std::vector<double> q_values;
  bool forced = false;
  std::string reason;

  Message to_message() const;
  static DialogueAction from_message(const Message& m);
};

// A line for the robot to say. Wire: {text, emotion, gesture, meta}.
struct Utterance {
  static constexpr const char* type_name = "utterance";
  Header header;
  std::string text;
  std::string emotion;
  std::string gesture;
  nlohmann::json meta = nlohmann::json::object();

  Message to_message() const;
  static Utterance from_message(const Message& m);
};

// Anything else: a JSON object. Wire: {fields:{...}}.
struct Record {
  static constexpr const char* type_name = "record";
  Header header;
  nlohmann::json fields = nlohmann::json::object();

  Message to_message() const;
  static Record from_message(const Message& m);
};

// Every type name above, for validation and listing.
const std::vector<std::string>& known_types();
bool is_known_type(std::string_view type);
// True when an output of type `from` may feed an input of type `to`.
bool types_compatible(std::string_view from, std::string_view to);

}  // namespace vita::msg
