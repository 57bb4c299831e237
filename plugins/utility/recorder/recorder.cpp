// utility.recorder: writes every message it receives as one JSON line, flushed (and
// optionally fsynced) per message, so a crash loses at most the line being written.
#include <vita/vita.hpp>

#include <unistd.h>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace {

class Recorder final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("utility.recorder", vita::Kind::utility, "Records messages as JSON lines");
    c.input("in", "any", "Messages to record");
    c.param("file", vita::ParamType::path, "The JSON-lines file to write").def(nullptr);
    c.param("append", vita::ParamType::boolean, "Append instead of replacing the file").def(false);
    c.param("fsync", vita::ParamType::boolean, "fsync after every line (durable, slower)").def(false);
    return c;
  }

  ~Recorder() override {
    if (file_) std::fclose(file_);
  }

  void configure(const vita::Params& p) override {
    path_ = p.get<std::string>("file");
    fsync_ = p.get<bool>("fsync");
    std::error_code ec;
    const auto dir = std::filesystem::path(path_).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir, ec);
    file_ = std::fopen(path_.c_str(), p.get<bool>("append") ? "a" : "w");
    if (!file_) throw vita::ConfigError("file", "cannot write " + path_ + ": " + std::strerror(errno));
  }

  void on_message(vita::Context&, const vita::Input& in) override {
    const auto& m = in.message;
    nlohmann::json line = {{"t_wall_ns", m.header.wall_ns},
                           {"t_steady_ns", m.header.steady_ns},
                           {"source", m.header.source},
                           {"seq", m.header.seq},
                           {"type", m.type},
                           {"body", m.body.json()}};
    if (m.type == vita::msg::FeatureVector::type_name) {
      // Features are small and the point of a record: write their values, not a blob size.
      const auto f = vita::msg::FeatureVector::from_message(m);
      nlohmann::json values = nlohmann::json::object();
      for (Eigen::Index i = 0; i < f.values.size(); ++i)
        values[i < static_cast<Eigen::Index>(f.names.size()) ? f.names[i] : std::to_string(i)] = f.values[i];
      line["body"] = {{"values", values}};
    } else if (!m.blobs.empty()) {
      nlohmann::json sizes = nlohmann::json::array();
      for (const auto& b : m.blobs) sizes.push_back(b.size());
      line["blob_bytes"] = sizes;  // payloads are not copied into the record
    }
    if (in.dropped_before) line["dropped_before"] = in.dropped_before;
    const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
    if (std::fwrite(text.data(), 1, text.size(), file_) != text.size() || std::fflush(file_) != 0)
      throw std::runtime_error("writing " + path_ + " failed: " + std::strerror(errno));
    if (fsync_ && ::fsync(::fileno(file_)) != 0)
      throw std::runtime_error("fsync of " + path_ + " failed: " + std::strerror(errno));
  }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  bool fsync_ = false;
};

}  // namespace

VITA_PLUGIN(Recorder)
