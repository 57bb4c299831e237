#include <vita_test/fake_openai_server.hpp>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <algorithm>
#include <cctype>
#include <sstream>

namespace vita_test {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using nlohmann::json;

struct FakeOpenAiServer::Impl {
  asio::io_context io;
  tcp::acceptor acceptor{io};
};

std::string RecordedRequest::header(const std::string& name) const {
  auto it = headers.find(name);
  return it == headers.end() ? std::string() : it->second;
}

json RecordedRequest::json() const { return nlohmann::json::parse(body); }

FakeOpenAiServer::FakeOpenAiServer() : impl_(std::make_unique<Impl>()) {
  tcp::endpoint where(asio::ip::make_address("127.0.0.1"), 0);
  impl_->acceptor.open(where.protocol());
  impl_->acceptor.set_option(tcp::acceptor::reuse_address(true));
  impl_->acceptor.bind(where);
  impl_->acceptor.listen();
  port_ = impl_->acceptor.local_endpoint().port();
  acceptor_thread_ = std::thread([this] { accept_loop(); });
}

FakeOpenAiServer::~FakeOpenAiServer() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  // A blocking accept() only returns for a connection, so make one.
  try {
    asio::io_context io;
    tcp::socket poke(io);
    poke.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port_));
  } catch (const std::exception&) {
  }
  acceptor_thread_.join();
  std::vector<std::thread> threads;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // Wakes connections still reading a request from a client that sends nothing.
    for (auto& s : sockets_) {
      boost::system::error_code ec;
      static_cast<tcp::socket*>(s.get())->shutdown(tcp::socket::shutdown_both, ec);
    }
    threads.swap(connections_);
  }
  for (auto& t : threads) t.join();
}

std::string FakeOpenAiServer::base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }

void FakeOpenAiServer::on(const std::string& path, Handler handler) {
  std::lock_guard<std::mutex> lock(mutex_);
  handlers_[path] = std::move(handler);
}

void FakeOpenAiServer::enqueue(const std::string& path, FakeReply reply) {
  std::lock_guard<std::mutex> lock(mutex_);
  queued_[path].push_back(std::move(reply));
}

void FakeOpenAiServer::set_chat_text(std::string text) {
  std::lock_guard<std::mutex> lock(mutex_);
  chat_text_ = std::move(text);
}

void FakeOpenAiServer::require_key(std::string key) {
  std::lock_guard<std::mutex> lock(mutex_);
  required_key_ = std::move(key);
}

std::vector<RecordedRequest> FakeOpenAiServer::requests() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return requests_;
}

void FakeOpenAiServer::release() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    released_ = true;
  }
  stop_cv_.notify_all();
}

bool FakeOpenAiServer::wait(std::chrono::milliseconds d) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (d.count() > 0) stop_cv_.wait_for(lock, d, [this] { return stopping_; });
  return !stopping_;
}

void FakeOpenAiServer::accept_loop() {
  for (;;) {
    auto socket = std::make_shared<tcp::socket>(impl_->io);
    boost::system::error_code ec;
    impl_->acceptor.accept(*socket, ec);
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    if (ec) continue;
    sockets_.push_back(socket);
    connections_.emplace_back([this, socket] { serve(socket); });
  }
}

void FakeOpenAiServer::serve(std::shared_ptr<void> handle) {
  auto& socket = *static_cast<tcp::socket*>(handle.get());
  beast::flat_buffer buffer;
  http::request<http::string_body> req;
  boost::system::error_code ec;
  http::read(socket, buffer, req, ec);
  if (ec) return;

  RecordedRequest rec;
  rec.method = std::string(req.method_string());
  rec.target = std::string(req.target());
  for (const auto& field : req) {
    std::string name(field.name_string());
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    rec.headers[name] = std::string(field.value());
  }
  rec.body = req.body();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    requests_.push_back(rec);
  }

  const FakeReply reply = answer(rec);
  if (!wait(reply.delay)) return;

  std::ostringstream head;
  head << "HTTP/1.1 " << reply.status << " " << http::obsolete_reason(static_cast<http::status>(reply.status))
       << "\r\nContent-Type: " << reply.content_type << "\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
  asio::write(socket, asio::buffer(head.str()), ec);
  for (std::size_t i = 0; i < reply.pieces.size() && !ec; ++i) {
    if (i > 0 && !wait(reply.piece_delay)) return;
    if (i == reply.hold_at) {
      std::unique_lock<std::mutex> lock(mutex_);
      // Bounded, so a client that never releases cannot hang the test run.
      stop_cv_.wait_for(lock, std::chrono::seconds(20), [this] { return stopping_ || released_; });
      if (stopping_) return;
    }
    const std::string& piece = reply.pieces[i];
    if (piece.empty()) continue;  // an empty chunk would end the body
    std::ostringstream chunk;
    chunk << std::hex << piece.size() << "\r\n" << piece << "\r\n";
    asio::write(socket, asio::buffer(chunk.str()), ec);
  }
  if (!ec && !reply.cut) asio::write(socket, asio::buffer(std::string("0\r\n\r\n")), ec);
  socket.shutdown(tcp::socket::shutdown_both, ec);
  socket.close(ec);
}

FakeReply FakeOpenAiServer::answer(const RecordedRequest& r) {
  Handler handler;
  std::string key;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto q = queued_.find(r.path());
    if (q != queued_.end() && !q->second.empty()) {
      FakeReply reply = std::move(q->second.front());
      q->second.pop_front();
      return reply;
    }
    if (auto h = handlers_.find(r.path()); h != handlers_.end()) handler = h->second;
    key = required_key_;
  }
  if (r.method != "POST") return error(405, "invalid_request_error", "Only POST is supported here");
  if (!key.empty()) {
    std::string sent = r.header("api-key");
    const std::string auth = r.header("authorization");
    if (auth.rfind("Bearer ", 0) == 0) sent = auth.substr(7);
    if (sent != key) {
      // Like the real API: the message shows the start and end of the key it got.
      const std::string shown = sent.size() > 8 ? sent.substr(0, 3) + "*****" + sent.substr(sent.size() - 4) : sent;
      return error(401, "invalid_request_error", "Incorrect API key provided: " + shown + ".", "invalid_api_key");
    }
  }
  if (handler) return handler(r);
  if (r.path() == "/v1/chat/completions") return default_chat(r);
  if (r.path() == "/v1/moderations") {
    std::map<std::string, double> zeros;
    for (const char* c :
         {"hate", "hate/threatening", "harassment", "harassment/threatening", "illicit", "illicit/violent", "self-harm",
          "self-harm/intent", "self-harm/instructions", "sexual", "sexual/minors", "violence", "violence/graphic"})
      zeros[c] = 0.0;
    return moderation(false, zeros);
  }
  return error(404, "invalid_request_error", "Unknown request URL: " + r.method + " " + r.path(), "unknown_url");
}

FakeReply FakeOpenAiServer::default_chat(const RecordedRequest& r) const {
  json body;
  try {
    body = r.json();
  } catch (const std::exception&) {
    return error(400, "invalid_request_error", "We could not parse the JSON body of your request.");
  }
  if (!body.contains("model") || !body.contains("messages") || !body["messages"].is_array() || body["messages"].empty())
    return error(400, "invalid_request_error", "model and messages are required");
  std::string text;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    text = chat_text_;
  }
  const std::string model = body["model"].get<std::string>();
  if (!body.value("stream", false)) return chat_json(text, model);
  return chat_stream(word_deltas(text), model);
}

std::vector<std::string> FakeOpenAiServer::word_deltas(const std::string& text) {
  std::vector<std::string> deltas;
  for (std::size_t b = 0; b < text.size();) {
    std::size_t e = text.find(' ', b + 1);
    if (e == std::string::npos) e = text.size();
    deltas.push_back(text.substr(b, e - b));
    b = e;
  }
  return deltas;
}

FakeReply FakeOpenAiServer::chat_json(const std::string& text, const std::string& model) {
  json body = {
      {"id", "chatcmpl-fake1"},
      {"object", "chat.completion"},
      {"created", 1700000000},
      {"model", model},
      {"choices",
       {{{"index", 0},
         {"message", {{"role", "assistant"}, {"content", text}, {"refusal", nullptr}, {"annotations", json::array()}}},
         {"logprobs", nullptr},
         {"finish_reason", "stop"}}}},
      {"usage", {{"prompt_tokens", 12}, {"completion_tokens", 8}, {"total_tokens", 20}}}};
  return raw(200, "application/json", {body.dump()});
}

std::string FakeOpenAiServer::sse_event(const json& data) { return "data: " + data.dump() + "\n\n"; }

FakeReply FakeOpenAiServer::chat_stream(const std::vector<std::string>& deltas, const std::string& model,
                                        const std::string& finish_reason) {
  auto chunk = [&](json delta, json reason) {
    return json{
        {"id", "chatcmpl-fake1"},
        {"object", "chat.completion.chunk"},
        {"created", 1700000000},
        {"model", model},
        {"system_fingerprint", "fp_fake"},
        {"choices", {{{"index", 0}, {"delta", std::move(delta)}, {"logprobs", nullptr}, {"finish_reason", reason}}}}};
  };
  std::vector<std::string> pieces;
  pieces.push_back(sse_event(chunk({{"role", "assistant"}, {"content", ""}}, nullptr)));
  for (const auto& d : deltas) pieces.push_back(sse_event(chunk({{"content", d}}, nullptr)));
  pieces.push_back(sse_event(chunk(json::object(), finish_reason)));
  pieces.push_back("data: [DONE]\n\n");
  return raw(200, "text/event-stream; charset=utf-8", std::move(pieces));
}

FakeReply FakeOpenAiServer::moderation(bool flagged, const std::map<std::string, double>& scores,
                                       const std::map<std::string, bool>& categories) {
  json cats = json::object(), values = json::object();
  for (const auto& [k, v] : scores) {
    values[k] = v;
    cats[k] = false;
  }
  for (const auto& [k, v] : categories) cats[k] = v;
  json body = {{"id", "modr-fake1"},
               {"model", "omni-moderation-latest"},
               {"results", {{{"flagged", flagged}, {"categories", cats}, {"category_scores", values}}}}};
  return raw(200, "application/json", {body.dump()});
}

FakeReply FakeOpenAiServer::error(int status, const std::string& type, const std::string& message,
                                  const std::string& code) {
  json body = {{"error",
                {{"message", message},
                 {"type", type},
                 {"param", nullptr},
                 {"code", code.empty() ? json(nullptr) : json(code)}}}};
  return raw(status, "application/json", {body.dump()});
}

FakeReply FakeOpenAiServer::raw(int status, const std::string& content_type, std::vector<std::string> pieces) {
  FakeReply r;
  r.status = status;
  r.content_type = content_type;
  r.pieces = std::move(pieces);
  return r;
}

FakeReply FakeOpenAiServer::speech(const std::string& audio, std::size_t piece_bytes) {
  std::vector<std::string> pieces;
  for (std::size_t at = 0; at < audio.size(); at += piece_bytes) pieces.push_back(audio.substr(at, piece_bytes));
  return raw(200, "application/octet-stream", std::move(pieces));
}

FakeReply FakeOpenAiServer::speech_sse(const std::string& audio, std::size_t piece_bytes) {
  std::vector<std::string> pieces;
  for (std::size_t at = 0; at < audio.size(); at += piece_bytes)
    pieces.push_back(sse_event({{"type", "speech.audio.delta"}, {"audio", base64(audio.substr(at, piece_bytes))}}));
  pieces.push_back(sse_event({{"type", "speech.audio.done"},
                              {"usage", {{"input_tokens", 12}, {"output_tokens", 340}, {"total_tokens", 352}}}}));
  return raw(200, "text/event-stream", std::move(pieces));
}

std::string FakeOpenAiServer::base64(std::string_view bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const auto v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                   static_cast<unsigned char>(bytes[i + 2]);
    for (int k = 3; k >= 0; --k) out += alphabet[(v >> (6 * k)) & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const auto v =
        (static_cast<unsigned char>(bytes[i]) << 16) | (two ? static_cast<unsigned char>(bytes[i + 1]) << 8 : 0);
    out += alphabet[(v >> 18) & 63];
    out += alphabet[(v >> 12) & 63];
    out += two ? alphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

}  // namespace vita_test
