#!/usr/bin/env bash
# On the node: the progress of the jobs tools/offline/start.sh started, every EVERY seconds (default 60), until all
# of them are done or WAIT seconds have passed (default: until all are done); then, with OUTPUT_DIR set, gather the
# outputs of the finished ones there (tools/offline/gather.sh, which reads COLLECT, MAX_MB, MAX_FILES, SPLIT_SIZE).
# usage: [WAIT=s] [EVERY=s] [OUTPUT_DIR=dir] [NODE_DIR=~/crossdex] bash tools/offline/watch.sh
set -uo pipefail
source tools/offline/lib.sh
t0=$(date +%s)
names=$(cd $node/jobs 2>/dev/null && ls)
[ -n "$names" ] || { echo "no jobs in $node/jobs"; exit 1; }
last() { grep -a -E "$1" $log | tail -${2:-1} | sed 's/\x1b\[[0-9;]*m//g' | tr -s ' ' | tr '\n' ' '; }  # of $log
report() {
  for n in $names; do
    if [ -e $node/jobs/$n/rc ]; then echo "[$n] done, rc=$(cat $node/jobs/$n/rc)"; continue; fi
    log=$(ls -t $node/logs/train-$n-*.log $node/logs/eval-$n-*.log $node/jobs/$n/*.log $node/logs/$n.log 2>/dev/null \
      | head -1)
    [ -s "$log" ] || { echo "[$n] starting"; continue; }
    it=$(last "Learning iteration")
    [ -n "$it" ] || { echo "[$n] $(tail -c 240 $log | tr '\n' ' ' | tr -s ' ')"; continue; }
    echo "[$n] $it|$(last "Iteration time:")|$(last "Collection time:")|$(last "Success/" 4)"
  done
}
all_done() { for n in $names; do [ -e $node/jobs/$n/rc ] || return 1; done; }
waited() { echo $(( $(date +%s) - t0 )); }
gpu() { command -v nvidia-smi > /dev/null && echo ", GPU: $(nvidia-smi --query-gpu=utilization.gpu,memory.used \
  --format=csv,noheader | tr '\n' ' ')"; }
every=${EVERY:-60}
while { [ -z "${WAIT:-}" ] || [ "$(waited)" -lt "$WAIT" ]; } && ! all_done; do
  echo "--- $(waited) s$(gpu)"
  report
  pause=$every; [ -n "${WAIT:-}" ] && [ $(( WAIT - $(waited) )) -lt $pause ] && pause=$(( WAIT - $(waited) ))
  [ "$pause" -gt 0 ] && sleep $pause
done
echo "--- $(waited) s"; report
grep -h -E "Error|Traceback|^success|^result:" $node/logs/*.log 2>/dev/null | tail -12
if [ -n "${OUTPUT_DIR:-}" ]; then bash tools/offline/gather.sh; fi
