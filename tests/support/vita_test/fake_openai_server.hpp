// A real HTTP server on 127.0.0.1 that speaks the OpenAI API's wire format (docs:
// /work/shared/reference/formats.md section 6), for testing clients without the network:
// POST /v1/chat/completions as JSON or, with "stream": true, as server-sent events ending in
// `data: [DONE]`; POST /v1/moderations; POST /v1/audio/speech (audio bytes, or base64 deltas as
// server-sent events). Tests replace any answer (errors, delays, broken
// bodies, streams cut short) and read back every request it received.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace vita_test {

struct RecordedRequest {
  std::string method;
  std::string target;                          // path and query, e.g. /v1/moderations?api-version=1
  std::map<std::string, std::string> headers;  // names in lower case
  std::string body;

  std::string path() const { return target.substr(0, target.find('?')); }
  std::string header(const std::string& lower_case_name) const;  // "" when absent
  nlohmann::json json() const;                                   // the body; throws when not JSON
};

// One answer. The body is sent with chunked encoding, one chunk per piece, so a test
// controls exactly where the client's reads may end.
struct FakeReply {
  int status = 200;
  std::string content_type = "application/json";
  std::vector<std::string> pieces;
  std::chrono::milliseconds delay{0};        // before the status line
  std::chrono::milliseconds piece_delay{0};  // between pieces
  bool cut = false;                          // drop the connection after the pieces, leaving the body unfinished
  // Before sending pieces[hold_at], wait until the test calls release(): lets a test see
  // what the client did with the first pieces while the rest is still to come.
  std::size_t hold_at = static_cast<std::size_t>(-1);
};

class FakeOpenAiServer {
 public:
  using Handler = std::function<FakeReply(const RecordedRequest&)>;

  FakeOpenAiServer();  // listening on an ephemeral port when it returns
  ~FakeOpenAiServer();
  FakeOpenAiServer(const FakeOpenAiServer&) = delete;
  FakeOpenAiServer& operator=(const FakeOpenAiServer&) = delete;

  unsigned short port() const { return port_; }
  std::string base_url() const;  // http://127.0.0.1:<port>/v1

  // Replaces the handler of a path such as "/v1/chat/completions".
  void on(const std::string& path, Handler handler);
  // Answers given once each, in order, before the path's handler is used again.
  void enqueue(const std::string& path, FakeReply reply);
  // What the default chat handler answers (split into word-sized deltas when streaming).
  void set_chat_text(std::string text);
  // With a key set, requests must carry it (Bearer or api-key) or get OpenAI's 401, whose
  // message, like the real one, echoes part of the key that was sent.
  void require_key(std::string key);

  std::vector<RecordedRequest> requests() const;
  // Lets a reply held at hold_at go on (also before it gets there).
  void release();

  // Well-formed replies.
  static FakeReply chat_json(const std::string& text, const std::string& model = "fake-model");
  static FakeReply chat_stream(const std::vector<std::string>& deltas, const std::string& model = "fake-model",
                               const std::string& finish_reason = "stop");
  static std::string sse_event(const nlohmann::json& data);  // "data: {...}\n\n"
  // Word-sized deltas as a model streams them: "Hello", " there", "."-ended words keep their dot.
  static std::vector<std::string> word_deltas(const std::string& text);
  static FakeReply moderation(bool flagged, const std::map<std::string, double>& scores,
                              const std::map<std::string, bool>& categories = {});
  static FakeReply error(int status, const std::string& type, const std::string& message, const std::string& code = "");
  static FakeReply raw(int status, const std::string& content_type, std::vector<std::string> pieces);
  // /audio/speech: the audio bytes in pieces of `piece_bytes` (the API sends
  // application/octet-stream, chunked), or as speech.audio.delta events of that many bytes
  // each, then speech.audio.done.
  static FakeReply speech(const std::string& audio, std::size_t piece_bytes);
  static FakeReply speech_sse(const std::string& audio, std::size_t piece_bytes);
  static std::string base64(std::string_view bytes);

 private:
  void accept_loop();
  void serve(std::shared_ptr<void> socket);
  FakeReply answer(const RecordedRequest& request);
  FakeReply default_chat(const RecordedRequest& request) const;
  // Sleeps, waking early when the server stops; false when it stopped.
  bool wait(std::chrono::milliseconds d);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  unsigned short port_ = 0;
  std::thread acceptor_thread_;

  mutable std::mutex mutex_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  bool released_ = false;
  std::vector<std::thread> connections_;
  std::vector<std::shared_ptr<void>> sockets_;
  std::vector<RecordedRequest> requests_;
  std::map<std::string, Handler> handlers_;
  std::map<std::string, std::deque<FakeReply>> queued_;
  std::string chat_text_ = "That sounds like a lovely moment. What made it special for you?";
  std::string required_key_;
};

}  // namespace vita_test
