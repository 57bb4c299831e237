#!/bin/bash
# Checks that dependencies point down (docs/architecture.md):
#   - no file of a plugin, plugins/<kind>/<name>/, includes a file of another plugin's folder;
#   - no file of a support library, plugins/support/<lib>/, includes a plugin's file;
#   - no CMakeLists.txt of a plugin or support library links (target_link_libraries, or
#     vita_add_plugin's LIBRARIES) a target that another plugin's folder defines;
#   - nothing in core/ includes a file of plugins/ or links a target defined there.
# An include is resolved as the compiler would find it in this tree: beside the including file
# first, else any file of plugins/ or core/ whose path ends with it (the include folders), the
# including folder's own files winning over support's, support's over another plugin's.
#   check_includes.sh ROOT [EXCEPTIONS]
# EXCEPTIONS: a file of lines `path  # why`, files whose violations are known and tolerated for
# now; an exception whose file no longer violates fails too, so the list cannot go stale.
set -u
root=${1:?usage: check_includes.sh ROOT [EXCEPTIONS]}
exceptions_file=${2:+$(realpath "$2")}
cd "$root" || exit 2
if [ ! -d plugins ] || [ ! -d core ]; then
  echo "check_includes: $root has no plugins/ or core/" >&2
  exit 2
fi

# The folder a file belongs to: plugins/<kind>/<name>, or core.
owner() {
  case $1 in
    plugins/*/*/*) local rest=${1#plugins/}; local kind=${rest%%/*}; rest=${rest#*/}; echo "plugins/$kind/${rest%%/*}" ;;
    core/*) echo core ;;
    *) echo other ;;
  esac
}
is_support() { [[ $1 == plugins/support/* ]]; }
is_plugin() { [[ $1 == plugins/*/* && $1 != plugins/support/* ]]; }

mapfile -t files < <(find plugins core -type d -name node_modules -prune -o -type f -print | sort)
declare -A by_name  # base name -> paths, newline-separated
for f in "${files[@]}"; do
  b=${f##*/}
  by_name[$b]+="$f"$'\n'
done

declare -A tolerated used
if [ -n "$exceptions_file" ]; then
  while read -r path _; do
    [[ -z $path || $path == \#* ]] && continue
    tolerated[$path]=1
  done <"$exceptions_file"
fi

violations=0
report() {  # file message
  if [ -n "${tolerated[$1]:-}" ]; then
    used[$1]=1
    echo "tolerated: $1: $2"
  else
    echo "$1: $2"
    violations=$((violations + 1))
  fi
}

units=0 support_units=0 scanned=0 support_includes=0 support_links=0
for f in "${files[@]}"; do
  case $f in *.cpp|*.hpp|*.h|*.cc|*.in) ;; *) continue ;; esac
  from=$(owner "$f")
  [ "$from" = other ] && continue
  scanned=$((scanned + 1))
  dir=${f%/*}
  while IFS= read -r inc; do
    target=""
    if [ -f "$dir/$inc" ]; then
      target=$(realpath -m --relative-to=. "$dir/$inc")
    else
      best="" best_rank=9
      while IFS= read -r cand; do
        [[ -z $cand || $cand != */"$inc" ]] && continue
        o=$(owner "$cand")
        if [ "$o" = "$from" ]; then rank=0
        elif is_support "$o"; then rank=1
        else rank=2; fi
        if [ $rank -lt $best_rank ]; then best=$cand best_rank=$rank; fi
      done <<<"${by_name[${inc##*/}]:-}"
      target=$best
    fi
    [ -z "$target" ] && continue
    to=$(owner "$target")
    [ "$to" = "$from" ] && continue
    if is_support "$to"; then support_includes=$((support_includes + 1)); fi
    if [ "$from" = core ] && [[ $to == plugins/* ]]; then
      report "$f" "core includes $inc, which is $target"
    elif is_plugin "$to" && [[ $from == plugins/* ]]; then
      report "$f" "includes $inc, which is $target of another plugin's folder"
    fi
  done < <(sed -nE 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*[<"]([^>"]+)[>"].*/\1/p' "$f")
done

# CMake: which folder defines which target, then what each folder links.
cmake_text() {  # comments dropped, one line
  sed -e 's/#.*$//' "$1" | tr '\n' ' '
}
declare -A defined_in
for f in "${files[@]}"; do
  [[ $f == plugins/*/*/CMakeLists.txt ]] || continue
  o=$(owner "$f")
  units=$((units + 1))
  if is_support "$o"; then support_units=$((support_units + 1)); fi
  text=$(cmake_text "$f")
  for t in $(grep -oE 'add_library\([[:space:]]*[A-Za-z0-9_]+' <<<"$text" | sed -E 's/add_library\([[:space:]]*//'); do
    defined_in[$t]=$o
  done
  for call in $(grep -oE 'vita_add_plugin\([^)]*\)' <<<"$text" | tr ' ' '~'); do
    call=${call//\~/ }
    name=$(sed -nE 's/.*NAME[[:space:]]+([A-Za-z0-9_.]+).*/\1/p' <<<"$call")
    t=$(sed -nE 's/.*TARGET[[:space:]]+([A-Za-z0-9_]+).*/\1/p' <<<"$call")
    [ -z "$t" ] && t="vita_plugin_${name//./_}"
    defined_in[$t]=$o
  done
done
for f in "${files[@]}"; do
  [[ $f == */CMakeLists.txt ]] || continue
  from=$(owner "$f")
  [ "$from" = other ] && continue
  text=$(cmake_text "$f")
  for tok in $(grep -oE '(target_link_libraries|vita_add_plugin)\([^)]*\)' <<<"$text" | tr -c 'A-Za-z0-9_\n' ' '); do
    to=${defined_in[$tok]:-}
    [[ -z $to || $to == "$from" ]] && continue
    if is_support "$to"; then support_links=$((support_links + 1)); fi
    if [ "$from" = core ]; then
      report "$f" "core links $tok, defined in $to"
    elif is_plugin "$to"; then
      report "$f" "links $tok, defined in another plugin's folder $to"
    fi
  done
done

for path in "${!tolerated[@]}"; do
  if [ -z "${used[$path]:-}" ]; then
    echo "$path: listed in $exceptions_file but no longer violates: remove it from there"
    violations=$((violations + 1))
  fi
done

# A check that looked at nothing proves nothing.
if [ $units -eq 0 ] || [ $support_units -eq 0 ] || [ $scanned -eq 0 ] || [ $support_includes -eq 0 ] || [ $support_links -eq 0 ]; then
  echo "check_includes: nothing to check in $root ($units folders with a CMakeLists.txt, $support_units support libraries, $scanned sources, $support_includes includes of support, $support_links links of support)"
  exit 1
fi
echo "check_includes: $scanned sources and $units CMakeLists.txt of plugins/ ($support_units support libraries) and core/: $support_includes includes and $support_links links of support libraries, $violations violations"
[ $violations -eq 0 ]
