#!/usr/bin/env bash
# A call of its own on a warm GPU machine, after the call that trained or benchmarked: the warp kernel cache that
# call compiled (~/warpcache) comes back xz-compressed in $OUT/kernels/part.NN (15 MB each, at most 4: $OUT brings
# back 64 MiB in all, which a teacher's checkpoint parts and this cache do not fit in one call). Binaries and their
# meta files only: warp loads a module from them and regenerates the sources on a miss. Put the parts into
# .devkernels/ (git-ignored); a later session copies them to ~/wcstage in a call of their own and session.sh
# unpacks them before it trains (docs/training.md, "Kernels").
set -euo pipefail
cache=${WARP_CACHE_PATH:-$HOME/warpcache}
[ -d "$cache" ] || { echo "no kernel cache at $cache: run a teacher or a bench in this machine first" >&2; exit 1; }
echo "kernel cache: $(du -sh "$cache" | cut -f1)"
mkdir -p "$OUT/kernels"
tar cf - -C "$(dirname "$cache")" --exclude='*.cu' --exclude='*.cpp' "$(basename "$cache")" | xz -T0 -3 \
  | split -b 15M -d - "$OUT/kernels/part."
n=$(ls "$OUT/kernels" | wc -l)
if [ "$n" -gt 4 ]; then rm -rf "$OUT/kernels"; echo "kernel cache: $n parts, more than \$OUT can bring back" >&2; exit 1; fi
echo "kernel cache packed: $n parts, $(du -sh "$OUT/kernels" | cut -f1)"
