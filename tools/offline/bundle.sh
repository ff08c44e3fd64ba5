#!/usr/bin/env bash
# Build everything a run on a GPU node without internet needs and pack it into parts (docs/offline.md):
#   site    the Python packages the node lacks, from the wheels in WHEELS, installed into one folder
#   data    robots, reference data, the objects OBJS and their built scenes, the retarget nets models/ does not ship
#           (k = 9 for OBJECTIVES, and the k of KS), the start states of START_OBJS
# Each is one xz-compressed tar cut into parts of PART_SIZE: $BUNDLE_DIR/site.000, ..., data.000, ..., with their
# checksums and the tree's commit in $BUNDLE_DIR/index/ (tools/offline/unpack.sh puts them together on the node).
# Steps whose output exists are skipped, so a second run only packs again.
# usage: [OBJS=ycb5] [START_OBJS=...] [OBJECTIVES=dexpilot] [KS="1 3 18"] [CAPTURE_<obj>="..."] [WHEELS=wheels]
#          [BUNDLE_DIR=.bundle] [PART_SIZE=30M] bash tools/offline/bundle.sh          (make bundle)
#        bash tools/offline/bundle.sh commit     (make bundle-commit: only the commit record, index/commit)
#   OBJS        object names or a set (crossdex.objects.catalog); START_OBJS default: the same objects
#   CAPTURE_<obj>  that object's capture_start_states arguments, the name with every character but letters and
#               digits as _, e.g. CAPTURE_006_mustard_bottle="--approach side --scene cone=elliptic"
#   WHEELS      a folder of wheels for the node's Python (*.whl), or of a tar of them in parts (p*/part.*)
#   PART_SIZE   the size of one part, as split -b takes it (30M, 500M, 2G)
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
source tools/offline/lib.sh
bundle=${BUNDLE_DIR:-.bundle} part_size=${PART_SIZE:-30M}
for dir in "$bundle" "${WHEELS:-wheels}"; do  # the bundle and the wheels stay out of git
  case $dir in /*) ;; *) ex=${dir#./}; ex=/${ex%/}/
    grep -qxF "$ex" .git/info/exclude 2>/dev/null || echo "$ex" >> .git/info/exclude;; esac
done
if [ "${1:-}" = commit ]; then record_tree; echo "$bundle/index/commit: $(cat "$bundle/index/commit")"; exit 0; fi
py=.venv/bin/python
make setup
objs=$($py -c "import sys; from crossdex.objects.catalog import resolve_objects
print(*resolve_objects(sys.argv[1].replace(' ', ',')))" "${OBJS:-ycb5}")
start_objs=${START_OBJS:-$objs}

# build what is missing, by the project's own registry and file names (net_paths, start_states_path)
missing_nets() {  # K OBJECTIVE: the hands without that net, comma-separated
  $py -c "import sys; from crossdex.hands import resolve_hands; from crossdex.retarget.network import net_paths
print(','.join(h for h in resolve_hands('all') if not net_paths(h, int(sys.argv[1]), sys.argv[2])[0].exists()))" "$@"
}
for net in $(for o in ${OBJECTIVES:-dexpilot}; do echo 9:$o; done; for k in ${KS:-}; do echo $k:dexpilot; done); do
  k=${net%%:*} objective=${net#*:}; hands=$(missing_nets $k $objective)
  if [ -n "$hands" ]; then
    $py -m crossdex.cli retarget --hand "$hands" --k $k --objective $objective --samples 10000 --workers 2 --no-result
  fi
done
$py -m crossdex.cli objects --objects "$(echo $objs | tr ' ' ,)" --jobs 1 --out "$(mktemp -d)"
for o in $start_objs; do
  if $py -c "import sys; from crossdex.hands import resolve_hands; from crossdex.envs.start_states import \
start_states_path; sys.exit(any(not start_states_path(sys.argv[1], h).exists() for h in resolve_hands('train')))" "$o"
  then continue; fi
  capture_var=CAPTURE_$(echo "$o" | tr -c 'A-Za-z0-9\n' _); capture=(${!capture_var:-})
  $py -m crossdex.cli start-states --object "$o" --hands train --copies 4 --rounds 3 \
    --stages reach,approach,pregrasp,grasp --device cpu "${capture[@]}"
done

work=$(mktemp -d); trap 'chmod -R u+w "$work"; rm -rf "$work"' EXIT
assets="${CROSSDEX_ASSETS:-../shared/assets}" reference="${CROSSDEX_REFERENCE:-../shared/reference}"
cache="${CROSSDEX_CACHE:-.cache}" dropin="${CROSSDEX_OBJECTS:-$assets/objects/custom}"  # objects added by mesh
d=$work/data
mkdir -p $d/assets/objects/ycb $d/cache/objects $d/cache/retarget
cp -r "$assets/robots" "$assets/README.md" "$assets/robots_manifest.json" $d/assets/
cp "$assets/objects/ycb/objects.json" $d/assets/objects/ycb/
cp -r "$reference" $d/reference
for o in $objs; do
  if [ -d "$assets/objects/ycb/$o" ]; then cp -r "$assets/objects/ycb/$o" $d/assets/objects/ycb/
  else mkdir -p $d/assets/objects/custom && cp -r "$dropin/$o" $d/assets/objects/custom/; fi
  cp -r "$cache/objects/$o" $d/cache/objects/
done
for net in "$cache"/retarget/*/net-*.pt; do  # k = 9 and the k of KS, but not the nets models/ ships with the tree
  [ -e "$net" ] || continue
  hand=$(basename "$(dirname "$net")") k=$(basename "$net" | sed -E 's/^net-k([0-9]+)-.*/\1/')
  cmp -s "$net" "models/retarget/$hand/$(basename "$net")" && continue
  [ "$k" = 9 ] || [[ " ${KS:-} " == *" $k "* ]] || continue
  mkdir -p $d/cache/retarget/$hand && cp "$net" "${net%.pt}.json" $d/cache/retarget/$hand/
done
for o in $start_objs; do  # captured grasps (crossdex start-states) for start_state_fraction
  [ -d "$cache/start_states/$o" ] || continue
  mkdir -p $d/cache/start_states && cp -r "$cache/start_states/$o" $d/cache/start_states/
done
pack_stream data $d "$bundle" "$part_size"
echo "data: $(du -sh $d | cut -f1) in $(wc -l < "$bundle/index/data.sha256") parts" \
  "($(find $d/cache/retarget -name 'net-*.pt' | wc -l) retarget nets beside models/)"

wheels=${WHEELS:-wheels}
if ! ls "$wheels"/*.whl > /dev/null 2>&1 && ! ls "$wheels"/p*/part.* > /dev/null 2>&1; then
  echo "no wheels in $wheels: download them for the node's Python (docs/offline.md) and set WHEELS=folder" >&2; exit 1
fi
stamp=$bundle/index/site.sha256
if [ -e "$stamp" ] && [ "$(cat "$bundle/.site-part-size" 2>/dev/null)" = "$part_size" ] \
   && [ -z "$(find "$wheels" -newer "$stamp" -print -quit)" ]; then
  echo "site: up to date with $wheels ($(wc -l < "$stamp") parts)"
else
  mkdir "$work/whl" "$work/site"
  if ls "$wheels"/*.whl > /dev/null 2>&1; then cp "$wheels"/*.whl "$work/whl/"
  else cat "$wheels"/p*/part.* | tar -x -C "$work/whl"; fi
  for w in "$work"/whl/*.whl; do python3 -m zipfile -e "$w" "$work/site"; done  # a wheel install is an unzip
  rm -rf "$work/site/warp/examples" "$work/site/warp/tests"
  pack_stream site "$work/site" "$bundle" "$part_size"
  echo "$part_size" > "$bundle/.site-part-size"
  echo "site: $(du -sh "$work/site" | cut -f1) in $(wc -l < "$stamp") parts"
fi
record_tree
echo "$bundle: $(du -sh --exclude=index "$bundle" | cut -f1), commit $(cat "$bundle/index/commit")"
