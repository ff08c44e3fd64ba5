#!/usr/bin/env bash
# GPU-machine driver: run on the machine from the tree root after tools/device/pack.sh and the staging calls.
# usage: [HARD=s] [ENVS=n] [TAG=name] [CKPT_IN=model_N.pt] [SAVE=n] [SLIM=1] bash tools/device/run.sh teacher OBJ
#          MINUTES [fresh|resume] [EVAL_HANDS] [args]
#        [HARD=s] bash tools/device/run.sh eval NAME CKPT RULES [eval_cli args]
#        [HARD=s] [ENVS=n] bash tools/device/run.sh distill NAME OBJS [train_student args]
#        [HARD=s] [ENVS=n] [PRETRAINED=0] bash tools/device/run.sh finetune NAME HAND OBJ [finetune args]
#        bash tools/device/run.sh bench [bench_env args...]
#        bash tools/device/run.sh bench-student [bench_student args...]
#        bash tools/device/run.sh check [check_step_graph args...]
# teacher: ENVS (8192) envs for MINUTES of training (HARD caps the whole process, evaluation included); run dir
# ~/runs/OBJ[-TAG]; results, events and log in $OUT/run-OBJ[-TAG].tgz, the newest checkpoint split into 15 MB parts
# in $OUT/ckpt[-TAG] (SLIM=1: instead, the weights without the optimizer state in one file,
# $OUT/OBJ[-TAG]-model_N-slim.pt, crossdex.rl.checkpoint.slim_checkpoint). Two runs with different TAGs can share the
# GPU (an A/B): each gets its own warp kernel cache.
# distill and finetune take each object's teacher from ~/runs/<obj>/model_N.pt (trained on this machine) or else
# ~/ckpt-in/<obj>-model_N-slim.pt; finetune: PRETRAINED=0 is the No-Pretrain comparison (the teacher's env settings,
# random weights). START_AT=unix time: wait until then (e.g. until teachers trained beside it have stopped).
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
teacher_of() {  # an object's teacher: its newest checkpoint trained here, else a slim one carried in, else nothing
  ls -v $HOME/runs/$1/model_*.pt 2>/dev/null | tail -1 | grep . || ls -v $HOME/ckpt-in/$1-model_*-slim.pt 2>/dev/null \
    | tail -1
}
pack_run() {  # NAME LOG PATTERN [more files in ~]: the newest ~/runs/NAME/PATTERN checkpoint, slim, and the run's
  # archive (run folder without checkpoints, results, log) into $OUT
  local ck; ck=$(ls -v $HOME/runs/$1/$3 2>/dev/null | tail -1)
  [ -n "$ck" ] && slim $ck $OUT/$1-$(basename $ck .pt)-slim.pt
  tar czf $OUT/run-$1.tgz -C $HOME --exclude='*.pt' runs/$1 results/$1 $(basename $2) "${@:4}"
}
mode=$1; shift
if [ -n "${START_AT:-}" ]; then
  echo "waiting until $(date -u -d @$START_AT +%H:%M:%S) UTC"
  while [ "$(date +%s)" -lt "$START_AT" ]; do sleep 5; done
fi
if [ "$mode" = bench ] || [ "$mode" = bench-student ] || [ "$mode" = check ]; then
  # line by line into $OUT/<mode>.log (appended: several runs in one call), so a call cut short still brings back
  # what was measured; check: tools/check_step_graph.py (the CUDA-graph step against the eager one)
  declare -A tools=([bench]=tools/bench_env.py [bench-student]=tools/bench_student.py [check]=tools/check_step_graph.py)
  tool=${tools[$mode]}
  python3 -u $tool --results-dir $OUT/results "$@" 2>&1 | grep --line-buffered -v Warning \
    | tee -a $OUT/$mode.log | tail -40
  exit "${PIPESTATUS[0]}"
fi
if [ "$mode" = eval ]; then  # CKPT on every hand, once per success rule (comma-separated), into $OUT/run-NAME.tgz
  NAME=$1; CK=$2; RULES=$3; shift 3; RES_DIR=$HOME/results/$NAME; mkdir -p $RES_DIR
  export WARP_CACHE_PATH=$HOME/warpcache
  failed=0
  for rule in ${RULES//,/ }; do
    timeout ${HARD:-520} python3 -m crossdex.rl.eval_cli --ckpt $CK --results-dir $RES_DIR --success-rule $rule "$@" \
      > $HOME/eval-$NAME-$rule.log 2>&1
    rc=$?; [ $failed = 0 ] && failed=$rc
    echo "[$NAME] eval $rule rc=$rc"; grep -E "Error|success|result" $HOME/eval-$NAME-$rule.log | tail -4
  done
  tar czf $OUT/run-$NAME.tgz -C $HOME results/$NAME $(cd $HOME && ls eval-$NAME-*.log)
  exit $failed  # the first failing rule's status (every rule still ran)
fi
if [ "$mode" = distill ]; then  # a student of the teachers of OBJS (comma-separated) into $OUT/run-NAME.tgz: each
  # teacher from ~/runs/<obj>/model_N.pt (trained on this machine) or else ~/ckpt-in/<obj>-model_N-slim.pt
  NAME=$1; OBJS=$2; shift 2; RUN=$HOME/runs/$NAME; RES_DIR=$HOME/results/$NAME; mkdir -p $RUN $RES_DIR
  export WARP_CACHE_PATH=$HOME/warpcache
  experts=$HOME/experts-$NAME.yaml; echo "experts:" > $experts
  for o in ${OBJS//,/ }; do ck=$(teacher_of $o); [ -n "$ck" ] && echo "  $o: $ck" >> $experts; done
  grep -q "^  " $experts || echo "experts: {}" > $experts
  start=$(date +%s); LOG=$HOME/train-$NAME-$start.log
  timeout ${HARD:-520} python3 -m crossdex.rl.train_student --objects $OBJS --envs ${ENVS:-8192} --iters 100000 \
    --run-dir $RUN --results-dir $RES_DIR --experts $experts --teacher-runs $HOME/runs "$@" > $LOG 2>&1
  rc=$?
  echo "[$NAME] distill rc=$rc wall=$(( $(date +%s) - start )) s"; grep -E "Error|Traceback|success|result" $LOG | tail -8
  pack_run $NAME $LOG 'student_*.pt' $(basename $experts)  # the newest student, slim, beside the archive
  exit $rc
fi
if [ "$mode" = finetune ]; then  # HAND from OBJ's teacher (PRETRAINED=0: from scratch in the teacher's env)
  NAME=$1; HAND=$2; OBJ=$3; shift 3; RUN=$HOME/runs/$NAME; RES_DIR=$HOME/results/$NAME; mkdir -p $RUN $RES_DIR
  export WARP_CACHE_PATH=$HOME/warpcache
  ck=$(teacher_of $OBJ); [ -n "$ck" ] || { echo "[$NAME] no teacher of $OBJ" >&2; exit 1; }
  from=(--from $ck); [ "${PRETRAINED:-1}" = 0 ] && from+=(--method no_pretrain)  # its env settings, not its weights
  start=$(date +%s); LOG=$HOME/train-$NAME-$start.log
  timeout ${HARD:-520} python3 -m crossdex.rl.finetune --hand $HAND "${from[@]}" --envs ${ENVS:-8192} --iters 100000 \
    --run-dir $RUN --results-dir $RES_DIR "$@" > $LOG 2>&1
  rc=$?
  echo "[$NAME] finetune rc=$rc wall=$(( $(date +%s) - start )) s"; grep -E "Error|Traceback|success|KL|result" $LOG | tail -8
  pack_run $NAME $LOG 'model_*.pt'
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
