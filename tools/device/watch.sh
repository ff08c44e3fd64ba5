#!/usr/bin/env bash
# Watch the background jobs of tools/device/launch.sh for WAIT seconds or until all of them are done, printing each
# one's progress every minute; then copy what the finished ones wrote (~/jobs/<name>/: run-<name>.tgz, slim
# checkpoint) into $OUT, those of COLLECT only if it is set (names), each at most once (~/jobs/<name>/collected) and
# no more than MAX_MB (62) and MAX_FILES (8) in all: $OUT brings back 64 MiB in 8 files of at most 16 MB, about four
# slim teachers with their archives; a larger file (a finetune's slim checkpoint, 23 MB: it holds the prior too)
# comes in 15 MB parts NAME.part0, NAME.part1, ... (join them: cat NAME.part* > NAME).
# usage: WAIT=580 [COLLECT="031_spoon 054_softball"] bash tools/device/watch.sh
set -uo pipefail
t0=$(date +%s)
names=$(cd $HOME/jobs 2>/dev/null && ls)
[ -n "$names" ] || { echo "no jobs in ~/jobs"; exit 1; }
last() { grep -a -E "$1" $log | tail -${2:-1} | sed 's/\x1b\[[0-9;]*m//g' | tr -s ' ' | tr '\n' ' '; }  # of $log
report() {
  for n in $names; do
    if [ -e $HOME/jobs/$n/rc ]; then echo "[$n] done, rc=$(cat $HOME/jobs/$n/rc)"; continue; fi
    log=$(ls -t $HOME/train-$n-*.log $HOME/eval-$n-*.log $HOME/jobs/$n/*.log 2>/dev/null | head -1)
    [ -n "$log" ] || { echo "[$n] starting"; continue; }
    it=$(last "Learning iteration")
    [ -n "$it" ] || { echo "[$n] $(tail -c 240 $log | tr '\n' ' ' | tr -s ' ')"; continue; }
    echo "[$n] $it|$(last "Iteration time:")|$(last "Collection time:")|$(last "Success/" 4)"
  done
}
all_done() { for n in $names; do [ -e $HOME/jobs/$n/rc ] || return 1; done; }
while [ $(( $(date +%s) - t0 )) -lt "${WAIT:-560}" ] && ! all_done; do
  echo "--- $(( $(date +%s) - t0 )) s, GPU: $(nvidia-smi --query-gpu=utilization.gpu,memory.used --format=csv,noheader)"
  report
  rem=$(( ${WAIT:-560} - ($(date +%s) - t0) )); [ "$rem" -gt 0 ] && sleep $(( rem < 60 ? rem : 60 ))
done
echo "--- $(( $(date +%s) - t0 )) s"; report
room=$(( ${MAX_MB:-62} * 1048576 )) files=${MAX_FILES:-8}  # what $OUT may still bring back: 64 MiB, 8 files
part=$(( 15 * 1048576 ))  # and no file over 16 MB: larger ones go in parts (join: cat NAME.part* > NAME)
for n in ${COLLECT:-$names}; do
  d=$HOME/jobs/$n
  if [ -e $d/rc ] && [ ! -e $d/collected ]; then
    others=$(cd $d && ls | grep -v -E '^(rc|collected)$|\.tgz$|\.pt$')  # e.g. a check's results/ and log
    [ -n "$others" ] && tar czf $d/out-$n.tgz -C $d $others
    size=0 count=0
    for f in $d/*.tgz $d/*-slim.pt; do
      [ -e "$f" ] || continue
      s=$(stat -c %s "$f"); size=$(( size + s )); count=$(( count + (s + part - 1) / part ))
    done
    if [ "$size" -gt "$room" ] || [ "$count" -gt "$files" ]; then
      echo "not collected $n ($size bytes, $count files): \$OUT is full, watch again"; continue
    fi
    room=$(( room - size )) files=$(( files - count ))
    for f in $d/*.tgz $d/*-slim.pt; do
      [ -e "$f" ] || continue
      if [ "$(stat -c %s "$f")" -gt "$part" ]; then split -b $part -d -a 1 "$f" "$OUT/$(basename "$f").part"
      else cp "$f" $OUT/; fi
    done
    touch $d/collected; echo "collected $n: $(ls $d | tr '\n' ' ')"
  fi
done
grep -h -E "Error|Traceback|^success|^result:" $HOME/bg-*.log $HOME/train-*.log 2>/dev/null | tail -12
ls -la $OUT
