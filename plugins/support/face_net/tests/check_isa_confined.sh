#!/bin/sh
# Checks that a linked binary runs AVX instructions only inside the AVX kernels: every
# VEX/EVEX-encoded instruction (mnemonics starting with v) and every use of a ymm, zmm or mask
# register must sit in a function of vita::face_net::kernels::avx2 or ::avx512. Anything else would
# be baseline code that the linker replaced by an AVX copy (conv_kernels.hpp), and would crash
# with SIGILL on a CPU without AVX.
#   check_isa_confined.sh OBJDUMP BINARY...
set -eu
objdump=$1
shift
status=0
for binary in "$@"; do
  if ! "$objdump" -d --no-show-raw-insn -C "$binary" | awk -v binary="$binary" '
    /^[0-9a-f]+ <.*>:$/ { function_name = $0; next }
    /^ +[0-9a-f]+:\t/ {
      split($0, fields, "\t")
      instruction = fields[2]
      if (instruction ~ /^v/ || instruction ~ /%[yz]mm[0-9]|%k[0-7]/) {
        avx += 1
        if (function_name !~ /vita::face_net::kernels::avx(2|512)::/) outside[function_name] += 1
        else inside += 1
      }
    }
    END {
      n = 0
      for (f in outside) { print binary ": AVX outside the kernels in " f " (" outside[f] " instructions)"; n += 1 }
      if (inside == 0) { print binary ": no AVX kernel found (is it the right binary?)"; n += 1 }
      if (n == 0) print binary ": " inside " AVX instructions, all inside vita::face_net::kernels::avx2/avx512"
      exit n > 0
    }'; then
    status=1
  fi
done
exit $status
