#!/usr/bin/env bash
# Pack what a run on a GPU machine without these packages or assets needs beside the working tree (git-ignored):
#   .devassets/        robots, the objects OBJS, eigengrasps, built objects, the k = 9 retarget nets that models/ does not
#                      ship (models/retarget travels with the tracked tree), start states, the commit
#   .devnets/n1..nM    the other retarget nets (the k ablation's), 44 MB per folder, one staging call each
#   .devwheels/x1..xN  the wheels staged by ../shared/device/stage-wheels.sh (.devwheels/p*), unpacked into one
#                      site folder, xz-compressed and cut into PART-sized parts (default 30M: 4 parts; each fits one
#                      call's 64 MiB beside the tracked tree, about 21 MB with models/, and the last part rides with
#                      .devassets)
# usage: bash tools/device/pack.sh [OBJS]     (names or a set such as ycb5, the default; build them first:
#        tools/build_objects.py --objects ycb5, crossdex.retarget.cli --hand all)
# On the machine: copy x1..x(N-1) to ~/stage, one call each, then in a last call carrying .devassets and xN:
#   LIMIT=580 BENCH=250 bash tools/device/session.sh [train_teacher args]   (it unpacks the parts into ~/site)
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
objs=$(.venv/bin/python -c "import sys; from crossdex.objects.catalog import resolve_objects
print(*resolve_objects(sys.argv[1].replace(' ', ',')))" "${1:-ycb5}")  # names or a set, through the catalog
assets="${CROSSDEX_ASSETS:-../shared/assets}" reference="${CROSSDEX_REFERENCE:-../shared/reference}"
cache="${CROSSDEX_CACHE:-.cache}"
for p in /.devassets/ /.devnets/ /.devwheels/ /.devkernels/ /.devckpt/ /.devslim/; do grep -qx "$p" .git/info/exclude || echo "$p" >> .git/info/exclude; done

rm -rf .devassets && mkdir -p .devassets/assets/objects/ycb .devassets/cache/objects .devassets/cache/retarget
cp -r "$assets/robots" "$assets/README.md" "$assets/robots_manifest.json" .devassets/assets/
cp "$assets/objects/ycb/objects.json" .devassets/assets/objects/ycb/
cp -r "$reference" .devassets/reference
dropin="${CROSSDEX_OBJECTS:-$assets/objects/custom}"  # objects added by mesh (docs/objects.md)
for o in $objs; do
  if [ -d "$assets/objects/ycb/$o" ]; then cp -r "$assets/objects/ycb/$o" .devassets/assets/objects/ycb/
  else mkdir -p .devassets/assets/objects/custom && cp -r "$dropin/$o" .devassets/assets/objects/custom/; fi
  cp -r "$cache/objects/$o" .devassets/cache/objects/
done
# the k = 9 nets (every objective) ride with .devassets; the k ablation's go to .devnets/n1, n2, ... of at most
# NETS_MB (44) MB each, one staging call each: `mkdir -p ~/cache && cp -r .devnets/nN/. ~/cache/` (run.sh's cache)
rm -rf .devnets && bin=1 used=0
for net in "$cache"/retarget/*/net-*.pt; do
  hand=$(basename "$(dirname "$net")") dest=.devassets/cache/retarget/$hand
  cmp -s "$net" "models/retarget/$hand/$(basename "$net")" && continue  # shipped: it travels with the tree
  if [[ $(basename "$net") != net-k9-* ]]; then
    kb=$(du -k "$net" | cut -f1)
    if [ $((used + kb)) -gt $((${NETS_MB:-44} * 1024)) ]; then bin=$((bin + 1)) used=0; fi
    used=$((used + kb)) dest=.devnets/n$bin/retarget/$hand
  fi
  mkdir -p "$dest" && cp "$net" "${net%.pt}.json" "$dest/"
done
if [ -d "$cache/start_states" ]; then  # captured grasps (tools/capture_start_states.py) for start_state_fraction
  mkdir -p .devassets/cache/start_states
  for o in $objs; do
    if [ -d "$cache/start_states/$o" ]; then cp -r "$cache/start_states/$o" .devassets/cache/start_states/; fi
  done
fi
git rev-parse HEAD > .devassets/commit
echo ".devassets: $(du -sh .devassets | cut -f1) ($(find .devassets/cache/retarget -name 'net-*.pt' | wc -l) retarget nets beside models/)"
[ -d .devnets ] && echo ".devnets: $(du -sh .devnets/n* | tr '\t\n' ' ')(the k ablation's nets)"

ls .devwheels/p*/part.* > /dev/null || { echo "no .devwheels/p*: run bash ../shared/device/stage-wheels.sh" >&2; exit 1; }
if [ -e .devwheels/x1/part.00 ] && [ -z "$(find .devwheels/p* -newer .devwheels/x1/part.00)" ]; then
  echo ".devwheels/x*: up to date with .devwheels/p* ($(du -shc .devwheels/x* | tail -1 | cut -f1))"; exit 0
fi
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
mkdir "$work/whl" "$work/site"
cat .devwheels/p*/part.* | tar -x -C "$work/whl"
for w in "$work"/whl/*.whl; do python3 -m zipfile -e "$w" "$work/site"; done  # a wheel install is an unzip
rm -rf "$work/site/warp/examples" "$work/site/warp/tests"
rm -rf .devwheels/x* && mkdir -p "$work/parts"
tar -C "$work/site" -cf - . | xz -6 -T0 | split -b "${PART:-30M}" -d -a 2 - "$work/parts/part."
n=0
for p in "$work"/parts/part.*; do n=$((n+1)); mkdir -p ".devwheels/x$n"; mv "$p" ".devwheels/x$n/"; done
echo ".devwheels/x1..x$n: $(du -shc .devwheels/x* | tail -1 | cut -f1)"
