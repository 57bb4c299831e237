#!/usr/bin/env bash
# Issue 15, part 2, under ASan and UBSan: `vita simulate` (one job, then --jobs 2) with a robot
# that misses the stop deadline must not crash, and must name the node it abandoned. Builds
# only what that needs into its own folder (BUILD_DIR, default build-asan), after
# `.ci/dev.sh` has installed the packages. .ci/run calls it after the test suite; its cold build
# took 15 min wall (28 min of CPU) from a fresh clone on 2 quiet cores.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build-asan}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVITA_SANITIZE=ON "${launcher[@]}" >/dev/null
cmake --build "$build_dir" -j "${JOBS:-$(nproc)}" --target vita test_cli vita_plugin_test_stubborn \
  vita_plugin_sensor_simulated_coachee vita_plugin_moderation_local vita_plugin_policy_random \
  vita_plugin_utility_session vita_plugin_language_template
# A sanitizer's report ends the process with a non-zero status, which the tests treat as a crash.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# Both `vita simulate` cases of the [abandoned] tests (say and transcribe need more plugins);
# -w NoTests: a filter that matches nothing fails.
"$build_dir/bin/test_cli" -w NoTests "[abandoned]vita simulate*"
