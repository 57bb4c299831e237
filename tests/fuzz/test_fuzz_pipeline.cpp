// A bounded fuzz run of the pipeline loader and validator: the shipped configs/ files
// mutated byte by byte, generated deep nesting, include chains and cycles, and huge files,
// keys and numbers. The property: load_pipeline and validate return, with or without
// errors, and every error names a file; no crash, no hang, no exception. Each input runs in
// a child process, so a crash is reported with the input kept for replay. Inputs that ever
// crashed are in tests/fixtures/fuzz/pipeline and are replayed first.
//
// VITA_FUZZ_SEED and VITA_FUZZ_ITERATIONS replay or lengthen a run.
#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>

#include <vita_test/fuzz.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <iostream>
#include <map>

namespace fs = std::filesystem;
namespace fuzz = vita::test::fuzz;
using fuzz::pick;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";
const fs::path kRegressions = fs::path(VITA_SOURCE_DIR) / "tests/fixtures/fuzz/pipeline";
const fs::path kFound = fs::path(VITA_BINARY_DIR) / "fuzz-found/pipeline";

// One input: files by path relative to the work directory, and the one to load.
struct Input {
  std::map<std::string, std::string> files;
  std::string main;
};

int load_and_validate(const fs::path& file, vita::core::PluginRegistry& registry, std::string& report) {
  auto loaded = vita::core::load_pipeline(file, {});
  auto validated = vita::core::validate(loaded.spec, registry);
  for (const auto* list : {&loaded.errors, &validated.errors})
    for (const auto& d : *list)
      if (d.loc.file.empty() || d.message.empty()) {
        report = "an error that names no file or says nothing: " + d.str();
        return 1;
      }
  return 0;
}

std::string parts(fuzz::Rng& rng, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out += pick(rng, 0, 3) ? "." : " . ";
    out += pick(rng, 0, 5) ? "a" : "\"q.\"";
  }
  return out;
}

std::size_t depth(fuzz::Rng& rng) {
  static const std::size_t kDepths[] = {99, 100, 101, 102, 256, 257, 15000};
  return pick(rng, 0, 2) ? kDepths[pick(rng, 0, 6)] : pick(rng, 1, 200000);
}

std::string section(fuzz::Rng& rng) {
  switch (pick(rng, 0, 4)) {
    case 0: return "";
    case 1: return "[blackboard]\n";
    case 2: return "[pipeline]\n";
    case 3: return "[[node]]\nid = \"a\"\nplugin = \"utility.recorder\"\n[node.params]\n";
    default: return "[tree]\nroot = \"r\"\n[tree.nodes.r]\ntype = \"Log\"\ntext = \"x\"\n";
  }
}

Input generated(fuzz::Rng& rng) {
  Input in;
  in.main = "gen/main.toml";
  std::string& text = in.files[in.main];
  switch (pick(rng, 0, 9)) {
    case 0:  // dotted keys
      text = section(rng) + parts(rng, depth(rng)) + " = 1\n";
      break;
    case 1:  // [headers] and [[arrays of tables]]
      text = pick(rng, 0, 1) ? "[" + parts(rng, depth(rng)) + "]\nx = 1\n" : "[[" + parts(rng, depth(rng)) + "]]\n";
      break;
    case 2: {  // inline arrays and tables
      const std::size_t d = depth(rng);
      std::string open, close;
      for (std::size_t i = 0; i < d; ++i) {
        const bool table = pick(rng, 0, 1);
        open += table ? "{ k = " : "[";
        close.insert(0, table ? " }" : "]");
      }
      text = section(rng) + "v = " + open + "1" + close + "\n";
      break;
    }
    case 3: {  // a header, a dotted key and inline tables adding up
      const std::size_t d = pick(rng, 1, 120);
      text = "[" + parts(rng, d) + "]\n" + parts(rng, pick(rng, 1, 120)) + " = { x = [[{ y = 1 }]] }\n";
      break;
    }
    case 4: {  // an include chain
      const std::size_t n = pick(rng, 1, 60);
      for (std::size_t i = 0; i < n; ++i)
        in.files["gen/c" + std::to_string(i) + ".toml"] = "include = [\"c" + std::to_string(i + 1) + ".toml\"]\n";
      in.files["gen/c" + std::to_string(n) + ".toml"] =
          "[tree]\nroot = \"r\"\n[tree.nodes.r]\ntype = \"AlwaysSuccess\"\n";
      text = "include = \"c0.toml\"\n";
      break;
    }
    case 5: {  // an include cycle, or a file including itself
      const std::size_t n = pick(rng, 0, 5);
      for (std::size_t i = 0; i < n; ++i)
        in.files["gen/y" + std::to_string(i) + ".toml"] =
            "include = [\"y" + std::to_string(i + 1 == n ? 0 : i + 1) + ".toml\", \"main.toml\"]\n";
      text = n ? "include = [\"y0.toml\"]\n" : "include = [\"main.toml\"]\n";
      break;
    }
    case 6: {  // a long string, key or array
      const std::size_t n = pick(rng, 1, 3) * 300000;
      switch (pick(rng, 0, 2)) {
        case 0: text = "[blackboard]\ns = \"" + std::string(n, 'x') + "\"\n"; break;
        case 1: text = "[blackboard]\n" + std::string(n, 'k') + " = 1\n"; break;
        default: {
          text = "[blackboard]\nv = [";
          for (std::size_t i = 0; i < n / 4; ++i) text += "1.5,";
          text += "]\n";
        }
      }
      break;
    }
    case 7: {  // a 10 MB file
      const std::string line = pick(rng, 0, 1) ? "# padding padding padding\n" : "[[node]]\n";
      while (text.size() < 10 * 1024 * 1024) text += line;
      break;
    }
    case 8: {  // numbers at and past every edge
      static const char* kNumbers[] = {"0",
                                       "-0",
                                       "1e308",
                                       "-1e308",
                                       "5e-324",
                                       "nan",
                                       "inf",
                                       "-inf",
                                       "9223372036854775807",
                                       "-9223372036854775808",
                                       "99999999999999999999",
                                       "2e9",
                                       "1e-300",
                                       "0x7fffffffffffffff",
                                       "1_000_000_000_000"};
      auto num = [&] { return std::string(kNumbers[pick(rng, 0, 14)]); };
      text =
          "[pipeline]\ntick_hz = " + num() + "\nstop_deadline_ms = " + num() +
          "\n[[node]]\nid = \"a\"\nplugin = \"utility.recorder\"\ninputs = { in = { from = \"tree/status\", queue = " +
          num() + " } }\n[tree]\nroot = \"w\"\n[tree.nodes.w]\ntype = \"Wait\"\nms = " + num() + "\n";
      break;
    }
    default: {  // a named tree chain, deep and shared
      const std::size_t n = pick(rng, 1, 3) == 1 ? 20000 : pick(rng, 1, 300);
      const bool shared = pick(rng, 0, 1);
      text = "[tree]\nroot = \"n0\"\n[tree.nodes]\n";
      for (std::size_t i = 0; i < n; ++i) {
        const std::string next = "\"n" + std::to_string(i + 1) + "\"";
        text += "n" + std::to_string(i) + " = { type = \"Sequence\", children = [" + next +
                (shared ? ", " + next : "") + "] }\n";
      }
      text += "n" + std::to_string(n) + " = { type = \"AlwaysSuccess\" }\n";
    }
  }
  return in;
}

struct Seeds {
  std::vector<fs::path> files;  // relative to configs/
  std::vector<std::string> texts;
};

Seeds shipped() {
  Seeds s;
  for (const auto& e : fs::recursive_directory_iterator(kConfigs))
    if (e.is_regular_file() && e.path().extension() == ".toml") s.files.push_back(fs::relative(e.path(), kConfigs));
  std::sort(s.files.begin(), s.files.end());
  for (const auto& f : s.files) s.texts.push_back(fuzz::read_file(kConfigs / f));
  return s;
}

// Keeps a failing input where the report says; a multi-file one as a directory with main.toml.
fs::path keep(const Input& in) {
  if (in.files.size() == 1) return fuzz::keep(kFound, "crash", in.files.begin()->second, ".toml");
  std::string all;
  for (const auto& [name, text] : in.files) all += name + "\n" + text;
  const fs::path marker = fuzz::keep(kFound, "crash", all, ".dir");
  fs::remove(marker);
  const fs::path dir = marker;
  for (const auto& [name, text] : in.files) {
    const fs::path file = dir / (name == in.main ? "main.toml" : fs::path(name).filename());
    fs::create_directories(file.parent_path());
    fuzz::write_file(file, text);
  }
  return dir;
}

}  // namespace

TEST_CASE("the pipeline loader and validator survive a bounded fuzz run", "[fuzz][config]") {
  // Every plugin of this build, loaded once here, so children validate without dlopen.
  vita::core::PluginRegistry registry({VITA_PLUGIN_DIR, VITA_TEST_PLUGIN_DIR});
  for (const auto& name : registry.available()) {
    try {
      registry.load(name);
    } catch (const std::exception&) {  // the fixtures include refused libraries
    }
  }
  auto check_file = [&](const fs::path& file) {
    return fuzz::run_isolated([&](std::string& report) { return load_and_validate(file, registry, report); });
  };

  SECTION("inputs that once crashed") {
    std::size_t replayed = 0;
    for (const auto& kept : fuzz::kept(kRegressions, "crash-")) {
      const fs::path file = fs::is_directory(kept) ? kept / "main.toml" : kept;
      INFO(file.string());
      const auto outcome = check_file(file);
      CHECK(outcome.describe() == "passed");
      ++replayed;
    }
    CHECK(replayed >= 2);  // at least the deep-nesting ones of issue 15
  }

  SECTION("mutated shipped pipelines and generated inputs") {
    const std::uint64_t seed = fuzz::seed(15);
    const std::size_t runs = fuzz::iterations(1000);
    std::cout << "pipeline fuzz: seed " << seed << ", " << runs << " inputs (VITA_FUZZ_SEED, VITA_FUZZ_ITERATIONS)\n";
    fuzz::Rng rng(seed);
    const Seeds seeds = shipped();
    REQUIRE(!seeds.files.empty());

    // A copy of configs/, so a mutated file next to its seed still reaches the seed's includes.
    vita::test::TempDir work;
    fs::copy(kConfigs, work / "configs", fs::copy_options::recursive);
    std::size_t failures = 0;
    for (std::size_t i = 0; i < runs && failures < 5; ++i) {
      Input in;
      if (pick(rng, 0, 3) != 0) {
        const std::size_t s = pick(rng, 0, seeds.files.size() - 1);
        std::string text = seeds.texts[s];
        fuzz::mutate_some(text, rng, seeds.texts[pick(rng, 0, seeds.texts.size() - 1)]);
        in.main = (fs::path("configs") / seeds.files[s].parent_path() / "fuzz-input.toml").string();
        in.files[in.main] = std::move(text);
      } else {
        in = generated(rng);
      }
      for (const auto& [name, text] : in.files) {
        fs::create_directories((work / name).parent_path());
        fuzz::write_file(work / name, text);
      }
      const auto outcome = check_file(work / in.main);
      if (!outcome.ok()) {
        ++failures;
        const fs::path kept = keep(in);
        FAIL_CHECK("input " << i << " (seed " << seed << ") " << outcome.describe() << "; kept as " << kept.string()
                            << ": copy it into tests/fixtures/fuzz/pipeline/ with the fix");
      }
      for (const auto& [name, text] : in.files) fs::remove(work / name);
    }
  }
}
