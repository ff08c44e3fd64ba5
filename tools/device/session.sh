#!/usr/bin/env bash
# The last call on a GPU machine, after the calls that copy the first wheel parts to ~/stage (docs/training.md):
# unpack the site, train a teacher, then benchmark with the kernels it compiled. Run from the tree root in a call
# that carries .devassets and the last wheel part (.devwheels/x3).
# usage: LIMIT=580 BENCH=150 [OBJ=025_mug] [CKPT_IN=~/ckpt-in/model_N.pt] [CHECK=1]
#          bash tools/device/session.sh [train args]
#   LIMIT  seconds this call may use in all (a little under the call's limit and the session's device time left)
#   BENCH  seconds kept for the benchmarks at the end (0: none); the default-scene
#          bench at 8192 and 16384 envs first, then, time allowing, the variants at 8192 and the student group over
#          the five ablation objects at 8192 and 16384 (bench JSONs and log in $OUT/bench.tgz)
#   TEACHER=0: no teacher (a call that only checks and benchmarks)
#   CHECK=1: first tools/check_step_graph.py (1024 envs) and the bench of scene step_graph at 8192 envs (against the
#          default in the same process), before the teacher (which gets what is left)
#   the teacher (train hands evaluated, 128 episodes, no recording) gets LIMIT - BENCH if that is over 240 s: fresh,
#          or resumed from CKPT_IN (a checkpoint copied to the machine by a call of its own, docs/training.md)
#   the warp kernel cache: parts copied to ~/wcstage by earlier calls (from .devkernels, which an earlier session
#          brought back) are unpacked into ~/warpcache first; without them the kernels compile (380-400 s for the mug
#          scene on an H200, 2026-12-20); tools/device/pack_kernels.sh, in a call of its own after this one, brings
#          the compiled cache back (it does not fit beside the checkpoint: $OUT returns 64 MiB in all)
# e.g. LIMIT=580 BENCH=150 bash tools/device/session.sh --recipe grasp-curriculum --eval-rules forced_lift
#      LIMIT=580 BENCH=150 bash tools/device/session.sh --env "reward={fall_penalty: 10.0}" start_state_fraction=0.5
set -uo pipefail
t0=$(date +%s)
elapsed() { echo $(( $(date +%s) - t0 )); }
source tools/device/unpack.sh  # the site and an earlier kernel cache
bench=(bash tools/device/run.sh bench --steps 100 --object "${OBJ:-025_mug}")
fewer=(substeps=2 "contact_solref=[0.02,1.0]" stream_per_model=true)
left() { echo $(( $1 - $(elapsed) )); }
: "${LIMIT:?set LIMIT, the seconds this call may use}"
if [ "${CHECK:-0}" = 1 ]; then  # the CUDA-graph step first (docs/environment.md): agreement with eager, then speed
  mkdir -p $OUT/results
  timeout "$(left "$LIMIT")" bash tools/device/run.sh check --envs 1024 --steps 48 --object "${OBJ:-025_mug}"
  if [ "$(left "$LIMIT")" -gt 60 ]; then
    timeout "$(left "$LIMIT")" "${bench[@]}" --envs 8192 --variant --variant step_graph=true \
      --variant step_graph=true stream_per_model=true --variant step_graph=true "${fewer[@]}"
  fi
  echo "check done: $(elapsed) s"
fi
# the teacher before the benchmarks (after the check, with CHECK=1): on a fresh machine the mug scene's kernels take
# some 400 s to compile (2026-12-20, H200), which left a 240 s benchmark that went first without one figure; after the
# teacher they are cached and the bench measures
H=$(( $(left "$LIMIT") - ${BENCH:-0} ))
if [ "$H" -gt 240 ] && [ "${TEACHER:-1}" = 1 ]; then
  M=$(python3 -c "import sys; print(round((int(sys.argv[1]) - 150) / 60, 2))" "$H")
  mode=fresh; [ -n "${CKPT_IN:-}" ] && mode=resume
  echo "teacher ($mode): HARD=$H s, $M min of training"
  HARD=$H bash tools/device/run.sh teacher "${OBJ:-025_mug}" "$M" $mode train --eval-episodes 128 --no-record "$@"
else
  echo "no teacher: $H s left, TEACHER=${TEACHER:-1}"
fi
if [ "${BENCH:-0}" -gt 0 ] && [ "$(left "$LIMIT")" -gt 60 ]; then
  mkdir -p $OUT/results  # a bench cut off before its first JSON still leaves its log in the archive
  timeout "$(left "$LIMIT")" "${bench[@]}" --envs 8192,16384
  if [ "$(left "$LIMIT")" -gt 40 ]; then
    timeout "$(left "$LIMIT")" "${bench[@]}" --envs 8192 --variant stream_per_model=true --variant "${fewer[@]}" \
      --variant hand_collision=primitive "${fewer[@]}" \
      --variant hand_collision=primitive "${fewer[@]}" solver_iterations=8 ls_iterations=4
  fi
  if [ "$(left "$LIMIT")" -gt 40 ]; then  # the student's point clouds over the five ablation objects (issue 6)
    timeout "$(left "$LIMIT")" bash tools/device/run.sh bench --steps 100 --student --envs 8192,16384 --object ycb5
  fi
  echo "bench done: $(elapsed) s"
fi
if [ -d $OUT/results ]; then  # the check's and bench's JSONs and logs in one file ($OUT brings back 8)
  (cd $OUT && tar czf bench.tgz results $(ls *.log 2>/dev/null) && rm -rf results *.log)
fi
