// The pieces of vita_openai that need no server: SSE framing, sentence cutting, category
// mapping and key redaction.
#include <vita_openai/api.hpp>
#include <vita_openai/sentences.hpp>
#include <vita_openai/sse.hpp>

#include <catch2/catch.hpp>

#include <cstdlib>

using vita::openai::SentenceSplitter;
using vita::openai::SseParser;

namespace {

std::vector<std::string> parse_in_pieces(const std::string& stream, std::size_t piece) {
  SseParser p;
  std::vector<std::string> events;
  auto on = [&](const std::string& d) { events.push_back(d); };
  for (std::size_t i = 0; i < stream.size(); i += piece) p.feed(std::string_view(stream).substr(i, piece), on);
  p.finish(on);
  return events;
}

}  // namespace

TEST_CASE("SseParser frames events whatever the read boundaries", "[openai][sse]") {
  const std::string stream =
      ": ping\r\n\r\n"
      "data: {\"a\":1}\r\n\r\n"
      "event: message\nid: 7\ndata:{\"b\":2}\n\n"
      "data: line one\ndata: line two\n\n"
      "retry: 100\n\n"
      "data: [DONE]\n\n";
  const std::vector<std::string> expected = {"{\"a\":1}", "{\"b\":2}", "line one\nline two", "[DONE]"};
  for (std::size_t piece : {std::size_t(1), std::size_t(2), std::size_t(3), std::size_t(5), stream.size()}) {
    INFO("piece size " << piece);
    CHECK(parse_in_pieces(stream, piece) == expected);
  }
  // A stream closed right after its last data line still yields that event.
  CHECK(parse_in_pieces("data: x\n\ndata: [DONE]\n", 4) == std::vector<std::string>{"x", "[DONE]"});
  // Only one space after the colon is framing.
  CHECK(parse_in_pieces("data:  two spaces\n\n", 100) == std::vector<std::string>{" two spaces"});
}

TEST_CASE("SentenceSplitter cuts sentences as soon as they are complete", "[openai][sentences]") {
  SentenceSplitter s;
  CHECK(s.push("Hello there").empty());
  CHECK(s.push(".").empty());  // could still be "there.com" or an abbreviation
  CHECK(s.push(" How").front() == "Hello there.");
  CHECK(s.push(" are you?!").empty());
  CHECK(s.push("\" she asked").front() == "How are you?!\"");
  CHECK(s.finish() == "she asked");

  using vita::openai::split_sentences;
  CHECK(split_sentences("Dr. Smith paid 3.50 for it, e.g. a tea. Then he left…  Good.") ==
        std::vector<std::string>{"Dr. Smith paid 3.50 for it, e.g. a tea.", "Then he left…", "Good."});
  CHECK(split_sentences("A list:\n- first\n- second") == std::vector<std::string>{"A list:", "- first", "- second"});
  CHECK(split_sentences("She said \xE2\x80\x9Cthanks.\xE2\x80\x9D Nice.") ==
        std::vector<std::string>{"She said \xE2\x80\x9Cthanks.\xE2\x80\x9D", "Nice."});
  CHECK(split_sentences("   ").empty());

  // An ellipsis arriving a byte at a time is still one terminator.
  SentenceSplitter bytes;
  std::vector<std::string> got;
  for (char c : std::string("Well\xE2\x80\xA6 maybe. Yes")) {
    for (auto& x : bytes.push(std::string(1, c))) got.push_back(x);
  }
  got.push_back(bytes.finish());
  CHECK(got == std::vector<std::string>{"Well\xE2\x80\xA6", "maybe.", "Yes"});
}

TEST_CASE("OpenAI moderation categories fold into ours", "[openai][moderation]") {
  using vita::openai::our_category;
  CHECK(our_category("self-harm") == "self_harm");
  CHECK(our_category("self-harm/instructions") == "self_harm");
  CHECK(our_category("violence/graphic") == "violence");
  CHECK(our_category("sexual/minors") == "sexual");
  CHECK(our_category("harassment/threatening") == "harassment_hate");
  CHECK(our_category("hate") == "harassment_hate");
  CHECK(our_category("illicit/violent").empty());
}

TEST_CASE("Endpoint hides the key in any text it redacts", "[openai][key]") {
  ::setenv("VITA_TEST_REDACT_KEY", "sk-proj-abcdefghijklmnop", 1);
  vita::openai::Endpoint e({"http://127.0.0.1:1/v1/", "bearer", "VITA_TEST_REDACT_KEY", ""});
  ::unsetenv("VITA_TEST_REDACT_KEY");
  CHECK(e.base_url() == "http://127.0.0.1:1/v1");
  CHECK(e.url("/chat/completions") == "http://127.0.0.1:1/v1/chat/completions");
  CHECK(e.redact("key sk-proj-abcdefghijklmnop was bad") == "key [redacted] was bad");
  CHECK(e.redact("Incorrect API key provided: sk-pro*****mnop.") == "Incorrect API key provided: sk-[redacted].");
  CHECK(e.redact("task-list") == "task-list");
}
