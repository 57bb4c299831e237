// `vita rupture-data`: the interaction-rupture data set's files (docs/rupture.md). `synth`
// writes the synthetic set; `from-records` (session records to the same CSV files) is next.
#include "common.hpp"

#include <vita_rupture/synth.hpp>

#include <charconv>
#include <cmath>
#include <iostream>

namespace vita::cli {
namespace {

namespace rupture = vita::rupture;

const char* kRuptureDataHelp = R"(vita rupture-data synth --out DIR [options]

Writes the data files of interaction-rupture detection (docs/rupture.md: one CSV per
recording with the subject, time_s, the 25 eGeMAPS descriptors, the 35 OpenFace features and
a 0/1 label per row).

synth: a SYNTHETIC data set of the paper's shape, for tests and demos; it is not a model of
real ruptures (docs/rupture.md says what its signatures are). DIR gets one <subject>-r<n>.csv
per recording and a README.md saying so.
  --out DIR          where to write (created if needed); required
  --seed N           the same seed writes the same files; default 1
  --recordings N     default 100
  --minutes M        length of each recording; default 10
  --subjects N       recordings are dealt to N subjects in turn; default 25
  --rate N           rows per second; default 1 (as VITA's feature detectors publish)

from-records: not yet (it comes with the training command).

Exit codes: 0 written, 1 the files could not be written, 2 usage.
)";

bool parse_number(const std::string& s, double& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

int synth(const Args& args) {
  rupture::SynthOptions options;
  std::string out;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a != "--out" && a != "--seed" && a != "--recordings" && a != "--minutes" && a != "--subjects" && a != "--rate")
      return usage_error("unknown option '" + a + "'", kRuptureDataHelp);
    if (i + 1 >= args.size()) return usage_error(a + " needs a value", kRuptureDataHelp);
    const std::string& v = args[++i];
    long long n = 0;
    double x = 0;
    if (a == "--out") {
      out = v;
    } else if (a == "--seed") {
      if (!parse_int(v, n) || n < 0)
        return usage_error("--seed must be an integer >= 0, got '" + v + "'", kRuptureDataHelp);
      options.seed = static_cast<std::uint64_t>(n);
    } else if (a == "--minutes") {
      if (!parse_number(v, x) || x <= 0 || x > 24 * 60)
        return usage_error("--minutes must be a number in (0, 1440], got '" + v + "'", kRuptureDataHelp);
      options.minutes = x;
    } else {
      if (!parse_int(v, n) || n < 1 || n > 100000)
        return usage_error(a + " must be an integer in [1, 100000], got '" + v + "'", kRuptureDataHelp);
      (a == "--recordings" ? options.recordings
       : a == "--subjects" ? options.subjects
                           : options.rows_per_second) = static_cast<int>(n);
    }
  }
  if (out.empty()) return usage_error("synth needs --out DIR", kRuptureDataHelp);
  if (options.rows_per_second > 100) return usage_error("--rate must be at most 100", kRuptureDataHelp);
  std::size_t written = 0;
  try {
    written = rupture::write_synthetic(options, out);
  } catch (const std::exception& e) {
    std::cerr << "vita rupture-data: " << e.what() << "\n";
    return kInvalid;
  }
  std::cout << "rupture-data: wrote " << written << " synthetic recordings (" << options.minutes << " min, "
            << options.rows_per_second << " row(s)/s, seed " << options.seed << ") to " << out
            << "; they are synthetic, not a model of real ruptures (docs/rupture.md)\n";
  return kOk;
}

int cmd_rupture_data(const Args& args) {
  if (args.empty()) return usage_error("rupture-data needs a subcommand: synth", kRuptureDataHelp);
  if (args[0] == "synth") return synth(args);
  if (args[0] == "from-records")
    return usage_error("rupture-data from-records is not yet implemented (it comes with the training command)",
                       kRuptureDataHelp);
  return usage_error("unknown subcommand '" + args[0] + "' (synth)", kRuptureDataHelp);
}

const CommandRegistration registration({"rupture-data",
                                        "vita rupture-data synth --out DIR [--seed N] [--recordings N] [--minutes M]",
                                        kRuptureDataHelp, &cmd_rupture_data});

}  // namespace
}  // namespace vita::cli
