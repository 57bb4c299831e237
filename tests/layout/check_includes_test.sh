#!/bin/bash
# Runs check_includes.sh on small trees made here: a clean one passes, and each kind of
# violation it exists to catch makes it fail, naming the file.
#   check_includes_test.sh CHECK_INCLUDES_SH
set -u
check=${1:?usage: check_includes_test.sh CHECK_INCLUDES_SH}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0

# A tree of two plugins (kind/alpha with a library of its own), one support library and a core.
make_tree() {
  local t=$1
  mkdir -p "$t"/plugins/support/lib1/include/vita_lib1 "$t"/plugins/support/lib1/src \
           "$t"/plugins/kind/alpha/include/vita_alpha "$t"/plugins/kind/beta "$t"/core/src
  printf 'add_library(vita_lib1 STATIC src/a.cpp)\n' >"$t"/plugins/support/lib1/CMakeLists.txt
  printf '#pragma once\n' >"$t"/plugins/support/lib1/include/vita_lib1/a.hpp
  printf '#include "vita_lib1/a.hpp"\n#include <vector>\n' >"$t"/plugins/support/lib1/src/a.cpp
  cat >"$t"/plugins/kind/alpha/CMakeLists.txt <<'CM'
add_library(vita_alpha_lib STATIC lib.cpp)
vita_add_plugin(NAME kind.alpha SOURCES alpha.cpp
                LIBRARIES vita_alpha_lib vita_lib1)
CM
  printf '#pragma once\n' >"$t"/plugins/kind/alpha/include/vita_alpha/x.hpp
  printf '#pragma once\n' >"$t"/plugins/kind/alpha/common.hpp
  printf '#pragma once\n' >"$t"/plugins/kind/alpha/private.hpp
  printf '#include "vita_alpha/x.hpp"\n' >"$t"/plugins/kind/alpha/lib.cpp
  printf '#include "common.hpp"\n#include <vita_lib1/a.hpp>\n' >"$t"/plugins/kind/alpha/alpha.cpp
  cat >"$t"/plugins/kind/beta/CMakeLists.txt <<'CM'
vita_add_plugin(NAME kind.beta SOURCES beta.cpp LIBRARIES vita_lib1)
# target_link_libraries(${VITA_LAST_PLUGIN_TARGET} PRIVATE vita_alpha_lib)  (a comment)
add_dependencies(vita_plugin_kind_beta vita_plugin_kind_alpha)
CM
  printf '#pragma once\n' >"$t"/plugins/kind/beta/common.hpp
  printf '#include "common.hpp"\n#include "vita_lib1/a.hpp"\n// #include "vita_alpha/x.hpp"\n' >"$t"/plugins/kind/beta/beta.cpp
  printf 'add_library(vita_core STATIC src/core.cpp)\n' >"$t"/core/CMakeLists.txt
  printf '#pragma once\n' >"$t"/core/src/core.hpp
  printf '#include "core.hpp"\n#include <vita/vita.hpp>\n' >"$t"/core/src/core.cpp
}

# expect NAME STATUS PATTERN TREE [EXCEPTIONS]: the check exits with STATUS (0 or nonzero) and
# prints a line matching PATTERN.
expect() {
  local name=$1 want=$2 pattern=$3 tree=$4
  shift 4
  local out status
  out=$(bash "$check" "$tree" "$@" 2>&1)
  status=$?
  if { [ "$want" = 0 ] && [ $status -ne 0 ]; } || { [ "$want" != 0 ] && [ $status -eq 0 ]; }; then
    echo "FAIL $name: exit $status"; echo "$out" | sed 's/^/  | /'; failures=$((failures + 1)); return
  fi
  if ! grep -qE -- "$pattern" <<<"$out"; then
    echo "FAIL $name: no line matches '$pattern'"; echo "$out" | sed 's/^/  | /'; failures=$((failures + 1)); return
  fi
  echo "ok   $name"
}

n=0
fresh() { n=$((n + 1)); make_tree "$work/t$n"; echo "$work/t$n"; }

t=$(fresh); expect "clean tree passes" 0 ', 0 violations$' "$t"

t=$(fresh); printf '#include "vita_alpha/x.hpp"\n' >>"$t"/plugins/kind/beta/beta.cpp
expect "plugin includes another plugin's header" 1 '^plugins/kind/beta/beta.cpp: includes vita_alpha/x.hpp' "$t"

t=$(fresh); printf '#include "../alpha/private.hpp"\n' >>"$t"/plugins/kind/beta/beta.cpp
expect "plugin includes another plugin's file by a relative path" 1 '^plugins/kind/beta/beta.cpp: includes ../alpha/private.hpp' "$t"

t=$(fresh); printf 'target_link_libraries(${VITA_LAST_PLUGIN_TARGET} PRIVATE\n  vita_alpha_lib)\n' >>"$t"/plugins/kind/beta/CMakeLists.txt
expect "plugin links another plugin's library" 1 '^plugins/kind/beta/CMakeLists.txt: links vita_alpha_lib' "$t"

t=$(fresh); printf 'vita_add_plugin(NAME kind.gamma SOURCES beta.cpp\n  LIBRARIES vita_lib1 vita_alpha_lib)\n' >>"$t"/plugins/kind/beta/CMakeLists.txt
expect "plugin's LIBRARIES names another plugin's library" 1 '^plugins/kind/beta/CMakeLists.txt: links vita_alpha_lib' "$t"

t=$(fresh); printf '#include "vita_alpha/x.hpp"\n' >>"$t"/plugins/support/lib1/src/a.cpp
expect "support library includes a plugin's header" 1 '^plugins/support/lib1/src/a.cpp: includes vita_alpha/x.hpp' "$t"

t=$(fresh); printf '#include <vita_lib1/a.hpp>\n' >>"$t"/core/src/core.cpp
expect "core includes a support library" 1 '^core/src/core.cpp: core includes vita_lib1/a.hpp' "$t"

t=$(fresh); printf '#include "vita_alpha/x.hpp"\n' >>"$t"/core/src/core.cpp
expect "core includes a plugin's header" 1 '^core/src/core.cpp: core includes vita_alpha/x.hpp' "$t"

t=$(fresh); printf 'target_link_libraries(vita_core PRIVATE vita_lib1)\n' >>"$t"/core/CMakeLists.txt
expect "core links a support library" 1 '^core/CMakeLists.txt: core links vita_lib1' "$t"

t=$(fresh); printf '#include "vita_alpha/x.hpp"\n' >>"$t"/core/src/core.cpp
printf 'core/src/core.cpp  # known\n' >"$work/exceptions$n"
expect "a listed file is tolerated" 0 '^tolerated: core/src/core.cpp' "$t" "$work/exceptions$n"

t=$(fresh); printf 'core/src/core.cpp  # fixed long ago\n' >"$work/exceptions$n"
expect "a listed file that no longer violates fails" 1 '^core/src/core.cpp: listed in .* no longer violates' "$t" "$work/exceptions$n"

t=$(fresh); rm -rf "$t"/plugins/support "$t"/plugins/kind; mkdir -p "$t"/plugins
expect "a tree with nothing to check fails" 1 'nothing to check' "$t"

[ $failures -eq 0 ] && echo "all cases passed" || echo "$failures cases failed"
[ $failures -eq 0 ]
