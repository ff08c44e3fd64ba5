#!/usr/bin/env bash
# On the node, from the tree root: unpack what arrived (tools/offline/unpack.sh), copy the tree to
# $NODE_DIR/trees/<time> and start jobs from that copy in the background (each detached with setsid nohup, so it
# keeps running after the shell that started it ends), every training job stopping at one deadline
# (docs/offline.md). Returns at once: follow them with tools/offline/watch.sh, collect their outputs with
# tools/offline/gather.sh.
# usage: STOP_IN=s | DEADLINE=time  [OBJS="006_mustard_bottle 031_spoon"] [...] bash tools/offline/start.sh [train args]
#   STOP_IN  seconds from now at which every teacher stops training (crossdex teacher --stop-at), however long its
#            kernels take to compile; DEADLINE instead: a time as date -d reads it ("13:40", "2026-12-24 13:40 UTC")
#   EVAL_S   seconds after the deadline a job may take to evaluate and pack before it is killed (default 900)
#   OBJS     one teacher each (ENVS, default 8192 envs, fresh, evaluated on every hand after training); obj@tag is
#            another teacher of obj (job obj-tag), e.g. OBJS="025_mug 025_mug@mt_raw_a"
#   EXTRA_<name>="args": more crossdex teacher arguments for that job alone (its name with every character but letters
#            and digits as _; no spaces inside an argument), e.g. EXTRA_025_mug_mt_raw_a="--method mt_raw_a" (the
#            last --recipe wins; a second --scene, --env or --ppo adds to the first)
#   CKPTS=dir  checkpoints to copy into $NODE_DIR/ckpt-in: with INIT=1 a teacher whose slim checkpoint
#            <name>-model_N-slim.pt is there continues that run (--init-from: weights and iteration count, a fresh
#            optimizer); distill and finetune take teachers from there when none was trained on the node
#   EVAL_CKPT=path [EVAL_NAME=name]: also evaluate a checkpoint on every hand
#   DISTILL=objs  also distil those objects' teachers into a student (DISTILL_ARGS: more crossdex distill arguments)
#   FINETUNE="leap:025_mug leap:025_mug:no_pretrain": also finetune a hand from an object's teacher (no_pretrain: the
#            comparison from scratch; FINETUNE_ARGS: more finetune arguments)
#   THEN=s   DISTILL and FINETUNE wait for the teachers of OBJS to stop and then train for THEN seconds (without THEN
#            they start at once and stop at the deadline: teachers brought in)
#   BENCH="crossdex bench args": also a benchmark job (BENCH_AFTER=1: once every other job of this
#            start has ended, so that it measures the GPU alone); BENCH_STUDENT=1: the student's update
#            (tools/bench_student.py); CHECK=1: the CUDA-graph step against the eager one (tools/check_step_graph.py)
#   EPISODES (512) evaluation episodes per hand, SAVE (25) the checkpoint interval in iterations
# Each job writes to $NODE_DIR/jobs/<name>/ (its archive run-<name>.tgz, checkpoint, rc when done), its output to
# $NODE_DIR/logs/<name>.log.
set -uo pipefail
source tools/offline/lib.sh
bash tools/offline/unpack.sh || exit 1
[ -d $node/site ] || echo "warning: no $node/site: the site parts have not all arrived" >&2
now=$(date +%s)
if [ -n "${DEADLINE:-}" ]; then stop_at=$(date -d "$DEADLINE" +%s) || exit 2
elif [ -n "${STOP_IN:-}" ]; then stop_at=$(( now + STOP_IN ))
else echo "set STOP_IN=seconds or DEADLINE=time: when the training jobs stop" >&2; exit 2; fi
eval_s=${EVAL_S:-900}
commit=$(tree_commit)  # the code these jobs run, named in their result files
case $commit in *-modified) echo "warning: the tree differs from its record: make bundle-commit before sending it" >&2
esac
tree=$node/trees/$(date -u +%Y%m%dT%H%M%S)-$$
mkdir -p $tree $node/logs $node/jobs
ex=(--exclude=./.git --exclude=./.venv --exclude=./.cache --exclude=./runs)
case $bundle in /*) ;; *) ex+=(--exclude="./${bundle#./}");; esac
tar cf - "${ex[@]}" . | tar xf - -C $tree
mkdir -p $tree/$bundle/index && cp -p $bundle/index/commit $bundle/index/tree.sha256 $tree/$bundle/index/ 2>/dev/null
if [ -n "${CKPTS:-}" ]; then mkdir -p $node/ckpt-in && cp "$CKPTS"/*.pt $node/ckpt-in/; fi
start_job() {  # name, then the job.sh arguments: detached, output in logs/<name>.log, rc in jobs/<name>/rc
  local name=$1; shift
  local dir=$node/jobs/$name
  if [ -d $dir ] && [ ! -e $dir/rc ]; then echo "not started $name: it is still running" >&2; return; fi
  if [ -d $dir ]; then mkdir -p $node/jobs-old && mv $dir $node/jobs-old/$name-$(date +%s); fi  # an earlier run's
  mkdir -p $dir
  # the redirections on the subshell itself: nothing of it holds this shell's output open
  (cd $tree && JOB_DIR=$dir CROSSDEX_COMMIT=$commit NODE_DIR=$node exec setsid nohup bash -c \
    'bash tools/offline/job.sh "$@"; echo $? > "$JOB_DIR/rc"' job "$@") > $node/logs/$name.log 2>&1 < /dev/null &
  started+=("$name"); echo "started $name: job.sh $*"
}
started=()
train_hard=$(( stop_at - now + eval_s ))  # a training job's cap: to its stop, then its evaluation
for spec in ${OBJS:-}; do
  o=${spec%@*}; tag=; [ "$spec" != "$o" ] && tag=${spec#*@}; name=$o${tag:+-$tag}
  init=(); ck=$(ls -v $node/ckpt-in/$name-model_*-slim.pt 2>/dev/null | tail -1)
  [ "${INIT:-0}" = 1 ] && [ -n "$ck" ] && init=(--init-from $ck)
  extra_var=EXTRA_$(echo "$name" | tr -c 'A-Za-z0-9\n' _); extra=(${!extra_var:-})
  TAG=$tag HARD=$train_hard SLIM=1 SAVE=${SAVE:-25} start_job $name teacher $o 100000 fresh train+test \
    --eval-episodes ${EPISODES:-512} --no-record --stop-at $stop_at "${init[@]}" "$@" "${extra[@]}"
done
if [ -n "${EVAL_CKPT:-}" ]; then
  mkdir -p $node/ckpt-in && cp "$EVAL_CKPT" $node/ckpt-in/
  HARD=$eval_s start_job ${EVAL_NAME:-eval} eval ${EVAL_NAME:-eval} $node/ckpt-in/$(basename "$EVAL_CKPT") \
    forced_lift,consecutive --hands all --envs-per-hand ${EPISODES:-512} --episodes ${EPISODES:-512}
fi
then_at=; then_stop=$stop_at; then_hard=$train_hard  # when the students and finetunes start, stop, are killed
if [ -n "${THEN:-}" ] && [ -n "${OBJS:-}" ]; then
  then_at=$(( stop_at + 30 )); then_stop=$(( then_at + THEN )); then_hard=$(( then_stop - now + eval_s ))
fi
if [ -n "${DISTILL:-}" ]; then  # e.g. DISTILL=025_mug,054_softball
  START_AT=$then_at HARD=$then_hard start_job student distill student "$DISTILL" --stop-at $then_stop \
    ${DISTILL_ARGS:-}
fi
for spec in ${FINETUNE:-}; do  # hand:object[:no_pretrain]
  IFS=: read -r hand obj how <<< "$spec"
  name=finetune-$hand-${how:-crossdex}-$obj
  START_AT=$then_at HARD=$then_hard PRETRAINED=$([ "$how" = no_pretrain ] && echo 0 || echo 1) start_job $name \
    finetune $name $hand $obj --stop-at $then_stop ${FINETUNE_ARGS:-}
done
if [ "${BENCH_STUDENT:-0}" = 1 ]; then HARD=$eval_s start_job bench-student bench-student --device cuda --steps 10; fi
if [ "${CHECK:-0}" = 1 ]; then HARD=$eval_s start_job step-graph-check check --envs 1024 --steps 48 --object 025_mug; fi
if [ -n "${BENCH:-}" ]; then  # last, so that BENCH_AFTER=1 waits for all the others
  after=; [ "${BENCH_AFTER:-0}" = 1 ] && after="${started[*]}"
  AFTER=$after HARD=$train_hard start_job bench bench $BENCH
fi
echo "commit $commit; training stops at $(date -u -d @$stop_at +%H:%M:%S) UTC${then_at:+; students and finetunes \
train $(date -u -d @$then_at +%H:%M:%S)-$(date -u -d @$then_stop +%H:%M:%S)}"
