// `vita say`: speaks a line with actuator.tts_flite into a WAV file. It runs the same plugins a
// session does (tts_flite -> speaker), in a pipeline of two nodes and a one-line tree, so the
// file is exactly what a headless session would leave.
#include "common.hpp"

#include <filesystem>
#include <fstream>
#include <iostream>

namespace vita::cli {
namespace {

namespace fs = std::filesystem;
using namespace vita::core;

const char* kSayHelp = R"(vita say TEXT --out FILE.wav [--voice slt|rms|awb|kal] [--rate HZ] [--speed X]

Synthesises TEXT offline with flite (actuator.tts_flite) and writes it to FILE.wav through
actuator.speaker, as a headless session would.

  --out FILE.wav   where to write (required); its directory must exist
  --voice NAME     slt (default), rms, awb or kal
  --rate HZ        output rate (default: the voice's own, 16000; kal 8000)
  --speed X        speaking rate relative to the voice's own, 0.5 to 2 (default 1)

Exit codes: 0 written, 1 synthesis or writing failed (a node abandoned at its stop deadline
included: it is named), 2 usage, 128+N stopped by signal N (SIGINT 130, SIGTERM 143, SIGHUP 129).
)";

int cmd_say(const Args& args) {
  std::string text, out, voice = "slt", rate = "0", speed = "1.0";
  bool have_text = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--out" || a == "--voice" || a == "--rate" || a == "--speed") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kSayHelp);
      const std::string& v = args[++i];
      (a == "--out" ? out : a == "--voice" ? voice : a == "--rate" ? rate : speed) = v;
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kSayHelp);
    } else if (!have_text) {
      text = a;
      have_text = true;
    } else {
      return usage_error("vita say takes one text (quote it), got also " + a, kSayHelp);
    }
  }
  if (!have_text) return usage_error("vita say needs the text to say", kSayHelp);
  if (out.empty()) return usage_error("vita say needs --out FILE.wav", kSayHelp);
  if (rate.empty() || rate.find_first_not_of("0123456789") != std::string::npos)
    return usage_error("--rate takes a whole number of Hz, got '" + rate + "'", kSayHelp);
  try {
    (void)std::stod(speed);
  } catch (const std::exception&) {
    return usage_error("--speed takes a number, got '" + speed + "'", kSayHelp);
  }

  const ScratchDir scratch_dir("vita-say");
  const fs::path& scratch = scratch_dir.path;
  const fs::path pipeline = scratch / "say.toml";
  std::ofstream(pipeline)
      << "[pipeline]\nname = \"say\"\nlog_level = \"warn\"\ntick_hz = 50\n\n"
      << "[[node]]\nid = \"tts\"\nplugin = \"actuator.tts_flite\"\n"
      << "params = { voice = " << toml_string(voice) << ", rate = " << rate << ", speed = " << speed
      << " }\ninputs = { utterance = \"tree/say\" }\n\n"
      << "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\n"
      << "params = { directory = " << toml_string(scratch.string()) << ", encoding = \"pcm16\" }\n"
      << "inputs = { audio = { from = \"tts/audio\", queue = 256, policy = \"block\" } }\n\n"
      << "[tree]\nroot = \"say\"\n\n[tree.nodes.say]\ntype = \"Sequence\"\nchildren = [\n"
      << "  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = " << toml_string(text)
      << " } },\n"
      << "  { type = \"WaitMessage\", topic = \"speaker/spoken\", since = \"start\", timeout_ms = 600000 },\n]\n";

  if (const int status = run_generated_pipeline(pipeline, "vita say: synthesis failed"); status != kOk) return status;
  std::error_code ec;
  fs::copy_file(scratch / "utterance-0001.wav", out, fs::copy_options::overwrite_existing, ec);
  if (ec) {
    std::cerr << "vita say: cannot write " << out << ": " << ec.message() << "\n";
    return kInvalid;
  }
  return kOk;
}

const CommandRegistration registration({"say", "vita say TEXT --out FILE.wav [--voice slt|rms|awb|kal]", kSayHelp,
                                        &cmd_say, true});

}  // namespace
}  // namespace vita::cli
