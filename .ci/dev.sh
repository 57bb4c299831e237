#!/usr/bin/env bash
# One entry point for a fresh Debian 12 machine (as root) or a developer's checkout:
#   bash .ci/dev.sh demo    install what is missing, build, run a coaching session in the terminal
#   bash .ci/dev.sh test    install what is missing, build, run the whole test suite
# Environment: BUILD_DIR (default build), JOBS (default nproc), VITA_SANITIZE=ON for ASan/UBSan,
# VITA_COACHEE and VITA_WEEK for the demo session (default demo, 1).
set -euo pipefail

cd "$(dirname "$0")/.."
mode=${1:-}
case "$mode" in
  demo|test|build) ;;
  *) echo "usage: bash .ci/dev.sh demo|test|build" >&2; exit 2 ;;
esac

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libopencv-dev libboost-dev libtomlplusplus-dev libzmq3-dev cppzmq-dev
  catch2 libspdlog-dev nlohmann-json3-dev libcurl4-openssl-dev
  python3 python3-msgpack python3-zmq graphviz
  python3-imblearn
  libsndfile1-dev libasound2-dev flite flite1-dev
  libdlib-dev libdlib-data
  libpocketsphinx-dev libsphinxbase-dev pocketsphinx-en-us
  libroscpp-dev libstd-msgs-dev libsensor-msgs-dev python3-gencpp python3-genpy ros-core python3-rospy python3-std-msgs python3-sensor-msgs
  chromium
  python3-torch
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# npm ships data files some plugins read (see docs/dependencies.md); Debian's nodejs and npm
# provide the client when the machine has none.
if ! command -v npm >/dev/null; then
  echo "== installing: nodejs npm"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq && apt-get install -y -qq --no-install-recommends nodejs npm
fi
for manifest in plugins/*/*/package.json tests/*/package.json; do
  [ -f "$manifest" ] || continue
  dir=$(dirname "$manifest")
  if [ ! -d "$dir/node_modules" ] || [ "$manifest" -nt "$dir/node_modules" ]; then
    echo "== npm packages for $dir"
    (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
  fi
done

build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
echo "== configuring $build_dir"
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DVITA_SANITIZE="${VITA_SANITIZE:-OFF}" "${launcher[@]}" >/dev/null
# The demo needs only the CLI and its pipeline's plugins (target vita_demo); the tests and
# benchmarks are built by `test` and `build`.
target=()
[ "$mode" = demo ] && target=(--target vita_demo)
echo "== building${target[*]:+ ${target[*]}}"
cmake --build "$build_dir" -j "$jobs" "${target[@]}"

case "$mode" in
  demo)
    # A whole adaptive coaching session in the terminal: type the answers, Ctrl-D ends it.
    echo "== running configs/pipelines/console.toml (coachee ${VITA_COACHEE:-demo}, week ${VITA_WEEK:-1})"
    "$build_dir/bin/vita" run configs/pipelines/console.toml --coachee "${VITA_COACHEE:-demo}" --week "${VITA_WEEK:-1}"
    ;;
  test)
    echo "== running the test suite"
    ctest --test-dir "$build_dir" --output-on-failure -j "$jobs" --timeout 600
    ;;
esac
