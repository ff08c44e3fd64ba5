#!/usr/bin/env bash
# The last call on a GPU machine, after the calls that copy the first wheel parts to ~/stage (docs/training.md):
# unpack the site, benchmark, then train a teacher with whatever time the call has left. Run from the tree root in a
# call that carries .devassets and the last wheel part (.devwheels/x3).
# usage: LIMIT=580 BENCH=250 [OBJ=025_mug] bash tools/device/session.sh [train_teacher args...]
#   LIMIT  seconds this call may use in all (a little under the call's limit and the session's device time left)
#   BENCH  seconds from the start by which the benchmarks must end (0: no benchmark); the default-scene bench at
#          8192 and 16384 envs runs first, then, time allowing, the variants at 8192 and the student group over the
#          five ablation objects at 8192 and 16384 (bench JSONs and log in $OUT/bench.tgz)
#   the teacher (fresh, train hands evaluated, 128 episodes, no recording) gets the rest if more than 240 s are left
# e.g. LIMIT=580 BENCH=250 bash tools/device/session.sh --env "reward={fall_penalty: 10.0}" start_state_fraction=0.5 \
#        arm_action=delta
set -uo pipefail
t0=$(date +%s)
elapsed() { echo $(( $(date +%s) - t0 )); }
mkdir -p $HOME/stage
for p in .devwheels/x*/part.*; do [ -e "$p" ] && cp "$p" $HOME/stage/; done  # a part carried in this call
if ls $HOME/stage/part.* > /dev/null 2>&1; then
  mkdir -p $HOME/site
  cat $HOME/stage/part.* | python3 -c "import sys, tarfile; tarfile.open(fileobj=sys.stdin.buffer, mode='r|xz')\
.extractall(sys.argv[1], filter='fully_trusted')" $HOME/site && rm -f $HOME/stage/part.*
  echo "site unpacked: $(elapsed) s"
fi
export WARP_CACHE_PATH=$HOME/warpcache  # the teacher's cache (run.sh): its kernels are the bench's
bench=(bash tools/device/run.sh bench --steps 100 --object "${OBJ:-025_mug}")
fewer=(substeps=2 "contact_solref=[0.02,1.0]" stream_per_model=true)
left() { echo $(( $1 - $(elapsed) )); }
if [ "$(left "${BENCH:-0}")" -gt 60 ]; then
  mkdir -p $OUT/results  # a bench cut off before its first JSON still leaves its log in the archive
  timeout "$(left "$BENCH")" "${bench[@]}" --envs 8192,16384
  if [ "$(left "$BENCH")" -gt 40 ]; then
    timeout "$(left "$BENCH")" "${bench[@]}" --envs 8192 --variant stream_per_model=true --variant "${fewer[@]}" \
      --variant hand_collision=primitive "${fewer[@]}" \
      --variant hand_collision=primitive "${fewer[@]}" solver_iterations=8 ls_iterations=4
  fi
  if [ "$(left "$BENCH")" -gt 40 ]; then  # the student's point clouds over the five ablation objects (issue 6)
    timeout "$(left "$BENCH")" bash tools/device/run.sh bench --steps 100 --student --envs 8192,16384 --object ycb5
  fi
  tar czf $OUT/bench.tgz -C $OUT results bench.log && rm -rf $OUT/results $OUT/bench.log
  echo "bench done: $(elapsed) s"
fi
H=$(left "${LIMIT:?set LIMIT, the seconds this call may use}")
if [ "$H" -gt 240 ]; then
  M=$(python3 -c "import sys; print(round((int(sys.argv[1]) - 150) / 60, 2))" "$H")
  echo "teacher: HARD=$H s, $M min of training"
  HARD=$H bash tools/device/run.sh teacher "${OBJ:-025_mug}" "$M" fresh train --eval-episodes 128 --no-record "$@"
else
  echo "no teacher: $H s left"
fi
