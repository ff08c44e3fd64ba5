#!/usr/bin/env bash
# GPU-machine driver: run on the machine from the tree root after tools/device/pack.sh and the staging calls.
# usage: [HARD=s] [ENVS=n] [TAG=name] [CKPT_IN=model_N.pt] [SAVE=n] [SLIM=1] bash tools/device/run.sh teacher OBJ
#          MINUTES [fresh|resume] [EVAL_HANDS] [args]
#        [HARD=s] bash tools/device/run.sh eval NAME CKPT RULES [eval_cli args]
#        [HARD=s] [ENVS=n] bash tools/device/run.sh distill NAME OBJS [train_student args]
#        bash tools/device/run.sh bench [bench_env args...]
#        bash tools/device/run.sh check [check_step_graph args...]
# teacher: ENVS (8192) envs for MINUTES of training (HARD caps the whole process, evaluation included); run dir
# ~/runs/OBJ[-TAG]; results, events and log in $OUT/run-OBJ[-TAG].tgz, the newest checkpoint split into 15 MB parts
# in $OUT/ckpt[-TAG] (SLIM=1: instead, the weights without the optimizer state in one file,
# $OUT/OBJ[-TAG]-model_N-slim.pt, crossdex.rl.checkpoint.slim_checkpoint). Two runs with different TAGs can share the
# GPU (an A/B): each gets its own warp kernel cache.
set -uo pipefail
export PYTHONPATH=$HOME/site:$PWD/src
D=${DEVASSETS:-$PWD/.devassets}
export CROSSDEX_ASSETS=$D/assets CROSSDEX_REFERENCE=$D/reference CROSSDEX_CACHE=$HOME/cache CROSSDEX_COMMIT=$(cat $D/commit)
mkdir -p $HOME/cache && cp -rn $D/cache/. $HOME/cache/
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv,noheader
slim() {  # checkpoint $1 -> $2 without its optimizer state (crossdex.rl.checkpoint.slim_checkpoint, ~1/3 the size)
  python3 -c "import sys; from crossdex.rl.checkpoint import slim_checkpoint; print(slim_checkpoint(*sys.argv[1:]))" \
    "$1" "$2"
}
mode=$1; shift
if [ "$mode" = bench ] || [ "$mode" = check ]; then
  # line by line into $OUT/<mode>.log (appended: several runs in one call), so a call cut short still brings back
  # what was measured; check: tools/check_step_graph.py (the CUDA-graph step against the eager one)
  tool=tools/bench_env.py; [ "$mode" = check ] && tool=tools/check_step_graph.py
  python3 -u $tool --results-dir $OUT/results "$@" 2>&1 | grep --line-buffered -v Warning \
    | tee -a $OUT/$mode.log | tail -40
  exit "${PIPESTATUS[0]}"
fi
if [ "$mode" = eval ]; then  # CKPT on every hand, once per success rule (comma-separated), into $OUT/run-NAME.tgz
  NAME=$1; CK=$2; RULES=$3; shift 3; RES_DIR=$HOME/results/$NAME; mkdir -p $RES_DIR
  export WARP_CACHE_PATH=$HOME/warpcache
  for rule in ${RULES//,/ }; do
    timeout ${HARD:-520} python3 -m crossdex.rl.eval_cli --ckpt $CK --results-dir $RES_DIR --success-rule $rule "$@" \
      > $HOME/eval-$NAME-$rule.log 2>&1
    echo "[$NAME] eval $rule rc=$?"; grep -E "Error|success|result" $HOME/eval-$NAME-$rule.log | tail -4
  done
  tar czf $OUT/run-$NAME.tgz -C $HOME results/$NAME $(cd $HOME && ls eval-$NAME-*.log)
  exit 0
fi
if [ "$mode" = distill ]; then  # a student of the teachers of OBJS (comma-separated) into $OUT/run-NAME.tgz: each
  # teacher from ~/runs/<obj>/model_N.pt (trained on this machine) or else ~/ckpt-in/<obj>-model_N-slim.pt
  NAME=$1; OBJS=$2; shift 2; RUN=$HOME/runs/$NAME; RES_DIR=$HOME/results/$NAME; mkdir -p $RUN $RES_DIR
  export WARP_CACHE_PATH=$HOME/warpcache
  experts=$HOME/experts-$NAME.yaml; echo "experts:" > $experts
  for o in ${OBJS//,/ }; do
    ck=$(ls -v $HOME/ckpt-in/$o-model_*-slim.pt 2>/dev/null | tail -1)
    if ! ls $HOME/runs/$o/model_*.pt > /dev/null 2>&1 && [ -n "$ck" ]; then echo "  $o: $ck" >> $experts; fi
  done
  grep -q "^  " $experts || echo "experts: {}" > $experts
  start=$(date +%s); LOG=$HOME/train-$NAME-$start.log
  timeout ${HARD:-520} python3 -m crossdex.rl.train_student --objects $OBJS --envs ${ENVS:-8192} --iters 100000 \
    --run-dir $RUN --results-dir $RES_DIR --experts $experts --teacher-runs $HOME/runs "$@" > $LOG 2>&1
  rc=$?
  echo "[$NAME] distill rc=$rc wall=$(( $(date +%s) - start )) s"; grep -E "Error|Traceback|success|result" $LOG | tail -8
  CK=$(ls -v $RUN/student_*.pt 2>/dev/null | tail -1)  # the newest student, slim, beside the archive
  [ -n "$CK" ] && slim $CK $OUT/$NAME-$(basename $CK .pt)-slim.pt
  tar czf $OUT/run-$NAME.tgz -C $HOME --exclude='*.pt' runs/$NAME results/$NAME $(basename $LOG) \
    $(basename $experts)
  exit $rc
fi
OBJ=$1; MIN=$2; RES=${3:-fresh}; EH=${4:-train}; shift 4 || shift $#
NAME=$OBJ${TAG:+-$TAG}; RUN=$HOME/runs/$NAME; RES_DIR=$HOME/results/$NAME; mkdir -p $RUN $RES_DIR
export WARP_CACHE_PATH=$HOME/warpcache${TAG:+-$TAG}
flags=(); [ "$RES" = resume ] && flags+=(--resume)
# CKPT_IN: a checkpoint carried in (e.g. joined from an earlier session's parts) to resume from
if [ -n "${CKPT_IN:-}" ]; then cp "$CKPT_IN" $RUN/; fi
start=$(date +%s)
timeout ${HARD:-520} python3 -m crossdex.rl.train_teacher --object $OBJ --envs ${ENVS:-8192} --iters 100000 --time-limit $MIN --save-interval ${SAVE:-50} \
  --run-dir $RUN --results-dir $RES_DIR --eval-hands $EH "${flags[@]}" "$@" > $HOME/train-$NAME-$start.log 2>&1
rc=$?
LOG=$HOME/train-$NAME-$start.log
echo "[$NAME] train rc=$rc wall=$(( $(date +%s) - start )) s"
grep -E "Learning iteration|Success/|Episode_Reward/r_(height|fall)|Env/(buffer_overflow|solver_limit)|Mean reward|Total timesteps|Computation" $LOG | tail -${LINES_SHOWN:-24} | sed "s/^/[$NAME] /"
grep -E "Error|Traceback|^success|^result:|resumed|weights taken" $LOG | tail -12 | sed "s/^/[$NAME] /"
CK=$(ls -v $RUN/model_*.pt 2>/dev/null | tail -1)
if [ -n "$CK" ] && [ "${SLIM:-0}" = 1 ]; then
  slim $CK $OUT/$NAME-$(basename $CK .pt)-slim.pt
elif [ -n "$CK" ]; then
  python3 -c "import sys; from crossdex.rl.checkpoint import split_file; print(split_file(sys.argv[1], sys.argv[2]))" \
    $CK $OUT/ckpt${TAG:+-$TAG}
fi
tar czf $OUT/run-$NAME.tgz -C $HOME --exclude='*.pt' runs/$NAME results/$NAME $(cd $HOME && ls train-$NAME-*.log)
ls -la $OUT/run-$NAME.tgz $OUT/ckpt${TAG:+-$TAG} $OUT/*-slim.pt 2>/dev/null
exit $rc
