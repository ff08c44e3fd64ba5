#!/usr/bin/env bash
# One job on the node, from a tree root, after tools/offline/unpack.sh; tools/offline/start.sh starts these in the
# background. Its outputs go to JOB_DIR (default $NODE_DIR/jobs/<name>), its run folder to $NODE_DIR/runs/<name>.
# usage: [HARD=s] [ENVS=n] [TAG=name] [CKPT_IN=model_N.pt] [SAVE=n] [SLIM=1] bash tools/offline/job.sh teacher OBJ
#          MINUTES [fresh|resume] [EVAL_HANDS] [crossdex teacher args]
#        [HARD=s] bash tools/offline/job.sh eval NAME CKPT RULES [crossdex eval args]
#        [HARD=s] [ENVS=n] bash tools/offline/job.sh distill NAME OBJS [crossdex distill args]
#        [HARD=s] [ENVS=n] [PRETRAINED=0] bash tools/offline/job.sh finetune NAME HAND OBJ [crossdex finetune args]
#        bash tools/offline/job.sh bench|bench-student|check [crossdex bench|bench_student|check_step_graph args]
# teacher: ENVS (8192) envs for MINUTES of training (HARD caps the whole process, evaluation included); results,
# events and log in JOB_DIR/run-OBJ[-TAG].tgz, the newest checkpoint beside it (SLIM=1: the weights without the
# optimizer state, OBJ[-TAG]-model_N-slim.pt, crossdex.rl.checkpoint.slim_checkpoint). Two teachers with different
# TAGs can share the GPU: each gets its own warp kernel cache.
# distill and finetune take each object's teacher from $NODE_DIR/runs/<obj>/model_N.pt (trained on this node) or
# else $NODE_DIR/ckpt-in/<obj>-model_N-slim.pt; finetune: PRETRAINED=0 is the No-Pretrain comparison (the teacher's
# env settings, random weights). START_AT=unix time: wait until then (e.g. until teachers beside it have stopped);
# AFTER="job ...": wait until those jobs have ended (their jobs/<name>/rc), e.g. a benchmark that should run alone.
set -uo pipefail
source tools/offline/lib.sh
mode=$1; shift
case $mode in teacher) NAME=$1${TAG:+-$TAG};; eval|distill|finetune) NAME=$1;; *) NAME=$mode;; esac
dest=${JOB_DIR:-$node/jobs/$NAME}; logs=$node/logs
mkdir -p "$dest" $logs $node/cache
export PYTHONPATH=$node/site:$PWD/src CROSSDEX_ASSETS=$node/data/assets CROSSDEX_REFERENCE=$node/data/reference
export CROSSDEX_CACHE=$node/cache CROSSDEX_COMMIT=${CROSSDEX_COMMIT:-$(tree_commit)}
export WARP_CACHE_PATH=$node/kernels
# the bundle's built files into the cache, one job at a time (jobs starting together would read half-copied files)
[ -d $node/data/cache ] && flock $node/cache.lock cp -rn $node/data/cache/. $node/cache/
command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv,noheader
slim() {  # checkpoint $1 -> $2 without its optimizer state (crossdex.rl.checkpoint.slim_checkpoint, ~1/3 the size)
  python3 -c "import sys; from crossdex.rl.checkpoint import slim_checkpoint; print(slim_checkpoint(*sys.argv[1:]))" \
    "$1" "$2"
}
teacher_of() {  # an object's teacher: its newest checkpoint trained here, else a slim one brought in, else nothing
  ls -v $node/runs/$1/model_*.pt 2>/dev/null | tail -1 | grep . || ls -v $node/ckpt-in/$1-model_*-slim.pt 2>/dev/null \
    | tail -1
}
pack_run() {  # NAME LOG PATTERN [more files in logs/]: the newest runs/NAME/PATTERN checkpoint, slim, and the run's
  # archive (run folder without checkpoints, results, log) into JOB_DIR
  local ck; ck=$(ls -v $node/runs/$1/$3 2>/dev/null | tail -1)
  [ -n "$ck" ] && slim $ck "$dest/$1-$(basename $ck .pt)-slim.pt"
  tar czf "$dest/run-$1.tgz" -C $node --exclude='*.pt' runs/$1 results/$1 logs/$(basename $2) "${@:4}"
}
if [ -n "${START_AT:-}" ]; then
  echo "waiting until $(date -u -d @$START_AT +%H:%M:%S) UTC"
  while [ "$(date +%s)" -lt "$START_AT" ]; do sleep 5; done
fi
for other in ${AFTER:-}; do
  echo "waiting for $other to end"
  while [ ! -e $node/jobs/$other/rc ]; do sleep 5; done
done
if [ "$mode" = bench ] || [ "$mode" = bench-student ] || [ "$mode" = check ]; then
  # line by line into JOB_DIR/<mode>.log (appended), so a job cut short still leaves what was measured
  case $mode in bench) cmd=(-m crossdex.cli bench);; bench-student) cmd=(tools/bench_student.py);;
    check) cmd=(tools/check_step_graph.py);; esac
  timeout ${HARD:-0} python3 -u "${cmd[@]}" --results-dir "$dest/results" "$@" 2>&1 \
    | grep --line-buffered -v Warning | tee -a "$dest/$mode.log" | tail -40
  exit "${PIPESTATUS[0]}"
fi
if [ "$mode" = eval ]; then  # CKPT on every hand, once per success rule (comma-separated), into JOB_DIR/run-NAME.tgz
  NAME=$1; CK=$2; RULES=$3; shift 3; RES_DIR=$node/results/$NAME; mkdir -p $RES_DIR
  failed=0
  for rule in ${RULES//,/ }; do
    timeout ${HARD:-0} python3 -m crossdex.cli eval --ckpt $CK --results-dir $RES_DIR --success-rule $rule \
      "$@" > $logs/eval-$NAME-$rule.log 2>&1
    rc=$?; [ $failed = 0 ] && failed=$rc
    echo "[$NAME] eval $rule rc=$rc"; grep -E "Error|success|result" $logs/eval-$NAME-$rule.log | tail -4
  done
  tar czf "$dest/run-$NAME.tgz" -C $node results/$NAME $(cd $node && ls logs/eval-$NAME-*.log)
  exit $failed  # the first failing rule's status (every rule still ran)
fi
if [ "$mode" = distill ]; then  # a student of the teachers of OBJS (comma-separated) into JOB_DIR/run-NAME.tgz
  NAME=$1; OBJS=$2; shift 2; RUN=$node/runs/$NAME; RES_DIR=$node/results/$NAME; mkdir -p $RUN $RES_DIR
  experts=$logs/experts-$NAME.yaml; echo "experts:" > $experts
  for o in ${OBJS//,/ }; do ck=$(teacher_of $o); [ -n "$ck" ] && echo "  $o: $ck" >> $experts; done
  grep -q "^  " $experts || echo "experts: {}" > $experts
  start=$(date +%s); LOG=$logs/train-$NAME-$start.log
  timeout ${HARD:-0} python3 -m crossdex.cli distill --objects $OBJS --envs ${ENVS:-8192} --iters 100000 \
    --run-dir $RUN --results-dir $RES_DIR --experts $experts --teacher-runs $node/runs "$@" > $LOG 2>&1
  rc=$?
  echo "[$NAME] distill rc=$rc wall=$(( $(date +%s) - start )) s"; grep -E "Error|Traceback|success|result" $LOG | tail -8
  pack_run $NAME $LOG 'student_*.pt' logs/$(basename $experts)  # the newest student, slim, beside the archive
  exit $rc
fi
if [ "$mode" = finetune ]; then  # HAND from OBJ's teacher (PRETRAINED=0: from scratch in the teacher's env)
  NAME=$1; HAND=$2; OBJ=$3; shift 3; RUN=$node/runs/$NAME; RES_DIR=$node/results/$NAME; mkdir -p $RUN $RES_DIR
  ck=$(teacher_of $OBJ); [ -n "$ck" ] || { echo "[$NAME] no teacher of $OBJ" >&2; exit 1; }
  from=(--from $ck); [ "${PRETRAINED:-1}" = 0 ] && from+=(--method no_pretrain)  # its env settings, not its weights
  start=$(date +%s); LOG=$logs/train-$NAME-$start.log
  timeout ${HARD:-0} python3 -m crossdex.cli finetune --hand $HAND "${from[@]}" --envs ${ENVS:-8192} \
    --iters 100000 --run-dir $RUN --results-dir $RES_DIR "$@" > $LOG 2>&1
  rc=$?
  echo "[$NAME] finetune rc=$rc wall=$(( $(date +%s) - start )) s"; grep -E "Error|Traceback|success|KL|result" $LOG | tail -8
  pack_run $NAME $LOG 'model_*.pt'
  exit $rc
fi
[ "$mode" = teacher ] || { echo "unknown job $mode: teacher, eval, distill, finetune, bench, bench-student, check" >&2; exit 2; }
OBJ=$1; MIN=$2; RES=${3:-fresh}; EH=${4:-train}; shift 4 || shift $#
RUN=$node/runs/$NAME; RES_DIR=$node/results/$NAME; mkdir -p $RUN $RES_DIR
export WARP_CACHE_PATH=$node/kernels${TAG:+-$TAG}
flags=(); [ "$RES" = resume ] && flags+=(--resume)
if [ -n "${CKPT_IN:-}" ]; then cp "$CKPT_IN" $RUN/; fi  # a checkpoint brought in to resume from
start=$(date +%s); LOG=$logs/train-$NAME-$start.log
timeout ${HARD:-0} python3 -m crossdex.cli teacher --object $OBJ --envs ${ENVS:-8192} --iters 100000 \
  --time-limit $MIN --save-interval ${SAVE:-50} --run-dir $RUN --results-dir $RES_DIR --eval-hands $EH "${flags[@]}" \
  "$@" > $LOG 2>&1
rc=$?
echo "[$NAME] train rc=$rc wall=$(( $(date +%s) - start )) s"
grep -E "Learning iteration|Success/|Episode_Reward/r_(height|fall)|Env/(buffer_overflow|solver_limit)|Mean reward|Total timesteps|Computation" $LOG | tail -${LINES_SHOWN:-24} | sed "s/^/[$NAME] /"
grep -E "Error|Traceback|^success|^result:|resumed|weights taken" $LOG | tail -12 | sed "s/^/[$NAME] /"
CK=$(ls -v $RUN/model_*.pt 2>/dev/null | tail -1)
if [ -n "$CK" ] && [ "${SLIM:-0}" = 1 ]; then slim $CK "$dest/$NAME-$(basename $CK .pt)-slim.pt"
elif [ -n "$CK" ]; then cp $CK "$dest/$NAME-$(basename $CK)"; fi
tar czf "$dest/run-$NAME.tgz" -C $node --exclude='*.pt' runs/$NAME results/$NAME $(cd $node && ls logs/train-$NAME-*.log)
ls -la "$dest"
exit $rc
