#!/usr/bin/env bash
# Issue 16, part 1: vita_core and `vita run|validate|plugins|graph` build and pass their tests
# with no plugin, OpenCV, dlib, PocketSphinx, flite or npm package. Configures its own folder
# (BUILD_DIR, default build-core) with the plugins and the tools off and OpenCV's lookup made to
# fail, builds everything that leaves (sdk, libs, core, vita, the fixture plugins of
# tests/plugins and the test programs of the core's areas), runs those tests, and checks that
# bin/vita links none of those libraries and that no compile command names node_modules.
# .ci/run calls it last.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build-core}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fail() { echo "core-only: $*" >&2; exit 1; }

cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" \
  -DVITA_BUILD_PLUGINS=OFF -DVITA_BUILD_TOOLS=OFF -DVITA_BUILD_BENCHMARKS=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON >/dev/null
# Nothing looked for what only plugins use: a lookup leaves its variable in the cache.
if grep -iE '^[^#/]*(opencv|dlib|pocketsphinx|sphinxbase|flite|lapack|sndfile|alsa)[^:]*:' "$build_dir/CMakeCache.txt" |
   grep -v '^CMAKE_DISABLE_FIND_PACKAGE_OpenCV:'; then
  fail "the configure step looked for a plugin's package (cache entries above)"
fi
if grep -q node_modules "$build_dir/compile_commands.json"; then
  fail "a compile command names node_modules: $(grep -m1 -o '[^ ]*node_modules[^ ]*' "$build_dir/compile_commands.json")"
fi

cmake --build "$build_dir" -j "${JOBS:-$(nproc)}"

# What bin/vita needs at run time, by its dynamic section and by the loader.
needed=$(readelf -d "$build_dir/bin/vita" | grep NEEDED || true)
loaded=$(ldd "$build_dir/bin/vita")
for lib in opencv dlib pocketsphinx sphinxbase flite lapack blas; do
  if grep -qi "$lib" <<<"$needed$loaded"; then fail "bin/vita links $lib:"$'\n'"$needed"; fi
done
ls "$build_dir"/bin | grep -q '^vita-' && fail "tools were built: $(ls "$build_dir"/bin | grep '^vita-' | tr '\n' ' ')"

# Every test program built here (the areas that need no real plugin: tests/CMakeLists.txt,
# VITA_CORE_TEST_AREAS), through ctest; -w NoTests in each entry fails one that runs nothing.
# tests/cli (and one of tests/bus) also hold cases that run real plugins or the tools; they are the
# ones left out here (and run in the full build).
needs_plugins='^(processes outside a tcp session|the build tree mirrors the install layout|vita plugins |the vita_demo target|the demo session|vita simulate|vita say |vita transcribe |vita moderate |vita validate refuses a language back-end|vita validate and vita run refuse a session whose answer timeout|vita run refuses (an exercise|moderation rules|a study|persona))'
ctest --test-dir "$build_dir" -j "${JOBS:-$(nproc)}" --output-on-failure --no-tests=error -E "$needs_plugins"
echo "core-only: ok ($(ls "$build_dir"/bin | tr '\n' ' '))"
