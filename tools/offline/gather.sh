#!/usr/bin/env bash
# On the node: copy what the finished jobs wrote ($NODE_DIR/jobs/<name>/: run-<name>.tgz, checkpoint, and anything
# else packed into out-<name>.tgz) into OUTPUT_DIR, each job once. Optional caps, none by default:
#   COLLECT="a b"  only these jobs
#   MAX_MB, MAX_FILES  at most this much in all (MiB, files) this time; a job that does not fit waits for the next
#   SPLIT_SIZE  files larger than this (split -b: 15M, 1G) come in parts NAME.part0, NAME.part1, ...
#               (join them: cat NAME.part* > NAME)
#   KERNELS=1   also the warp kernel cache, as parts kernels.000, ... of PART_SIZE (default 30M) with
#               index/kernels.sha256: put both into the bundle and the next start unpacks them (docs/offline.md)
# usage: OUTPUT_DIR=dir [COLLECT=...] [MAX_MB=n] [MAX_FILES=n] [SPLIT_SIZE=size] [KERNELS=1] bash tools/offline/gather.sh
set -uo pipefail
source tools/offline/lib.sh
: "${OUTPUT_DIR:?set OUTPUT_DIR, the folder the outputs go to}"
mkdir -p "$OUTPUT_DIR"
bytes() { numfmt --from=iec "$1"; }
room=${MAX_MB:+$(( MAX_MB * 1048576 ))} files=${MAX_FILES:-}
part=${SPLIT_SIZE:+$(bytes $SPLIT_SIZE)}
count_of() { [ -n "$part" ] && echo $(( ($1 + part - 1) / part )) || echo 1; }  # files a file of $1 bytes becomes
fits() {  # BYTES FILES: within what is left of the caps
  { [ -z "$room" ] || [ "$1" -le "$room" ]; } && { [ -z "$files" ] || [ "$2" -le "$files" ]; }
}
take() {  # BYTES FILES: count them against the caps
  [ -n "$room" ] && room=$(( room - $1 )); [ -n "$files" ] && files=$(( files - $2 )); return 0
}
put() {  # a file into OUTPUT_DIR, in parts when it is over SPLIT_SIZE
  if [ -n "$part" ] && [ "$(stat -c %s "$1")" -gt "$part" ]; then
    split -b $part -d -a 1 "$1" "$OUTPUT_DIR/$(basename "$1").part"
  else cp "$1" "$OUTPUT_DIR/"; fi
}
names=$(cd $node/jobs 2>/dev/null && ls)
for n in ${COLLECT:-$names}; do
  d=$node/jobs/$n
  [ -e $d/rc ] && [ ! -e $d/collected ] || continue
  others=$(cd $d && ls | grep -v -E '^(rc|collected)$|\.tgz$|\.pt$')  # e.g. a benchmark's results/ and log
  [ -n "$others" ] && tar czf $d/out-$n.tgz -C $d $others
  size=0 count=0
  for f in $d/*.tgz $d/*.pt; do
    [ -e "$f" ] || continue
    s=$(stat -c %s "$f"); size=$(( size + s )); count=$(( count + $(count_of $s) ))
  done
  if ! fits $size $count; then echo "not gathered $n ($size bytes, $count files): over MAX_MB or MAX_FILES"; continue; fi
  take $size $count
  for f in $d/*.tgz $d/*.pt; do [ -e "$f" ] && put "$f"; done
  touch $d/collected; echo "gathered $n: $(cd $d && ls | grep -v -E '^(rc|collected)$' | tr '\n' ' ')"
done
if [ "${KERNELS:-0}" = 1 ]; then
  if [ ! -d $node/kernels ]; then echo "no kernel cache in $node/kernels" >&2
  else
    tmp=$(mktemp -d)  # binaries and their meta files only: warp regenerates the sources on a miss
    pack_stream kernels $node/kernels $tmp ${PART_SIZE:-30M} --exclude='*.cu' --exclude='*.cpp'
    size=$(du -cb $tmp/kernels.* | tail -1 | cut -f1) count=$(( $(ls $tmp/kernels.* | wc -l) + 1 ))
    if fits $size $count; then
      take $size $count; mkdir -p "$OUTPUT_DIR/index" && mv $tmp/kernels.* "$OUTPUT_DIR/" \
        && mv $tmp/index/kernels.sha256 "$OUTPUT_DIR/index/"
      echo "kernel cache: $(( count - 1 )) parts"
    else echo "kernel cache not gathered ($size bytes, $count files): over MAX_MB or MAX_FILES"; fi
    rm -rf $tmp
  fi
fi
ls -la "$OUTPUT_DIR"
