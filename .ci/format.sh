#!/bin/sh
# Applies .clang-format to the C++ of core, sdk, libs, plugins, tools, tests and examples; with `check`, changes nothing and fails if any file would change.
cd "$(dirname "$0")/.." && git ls-files -z -- core sdk libs plugins tools tests examples | grep -z -E '\.(cpp|hpp|h)$' | xargs -0 clang-format --style=file $([ "$1" = check ] && echo --dry-run --Werror || echo -i)
