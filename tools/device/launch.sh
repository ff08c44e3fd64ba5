#!/usr/bin/env bash
# Start teachers of several objects side by side on one GPU machine, in the background, so that they run on across
# calls (a process in its own session outlives the call that started it while the machine stays warm), then watch
# them until the call's time is up (tools/device/watch.sh). Run from the tree root after the wheel-part calls, in a
# call that carries .devassets and the last wheel part; the jobs run from a copy of the tree in ~/work, so later
# calls need not carry anything for them.
# usage: OBJS="006_mustard_bottle 031_spoon" STOP_IN=1260 LIMIT=560 bash tools/device/launch.sh [train_teacher args]
#   OBJS     one teacher each (8192 envs, fresh, evaluated on every hand after training; run.sh teacher); obj@tag
#            is another teacher of obj in ~/runs/obj-tag (run.sh TAG), its arguments in EXTRA_obj_tag, e.g.
#            OBJS="025_mug 025_mug@mt_raw_a" EXTRA_025_mug_mt_raw_a="--method mt_raw_a"
#   STOP_IN  seconds from now at which every teacher stops training (train_teacher --stop-at), however long its
#            kernels took to compile; its evaluation comes after (HARD = STOP_IN + EVAL_S kills a job that hangs)
#   INIT=1   a teacher whose slim checkpoint <obj>-model_N-slim.pt earlier calls copied to ~/ckpt-in continues that
#            run (train_teacher --init-from: its weights and iteration count, a fresh optimizer)
#   EVAL_CKPT=path EVAL_NAME=name: also evaluate a checkpoint on every hand (run.sh eval), e.g. one carried in
#   EXTRA_<obj>="args": more train_teacher arguments for that object's teacher alone (the job's name with every
#            character but letters and digits as _; no spaces inside an argument), e.g.
#            EXTRA_006_mustard_bottle="--recipe grasp-curriculum-tall" (the last --recipe wins; a second --scene,
#            --env or --ppo adds to the call's, e.g. EXTRA_025_mug_elliptic="--scene cone=elliptic")
#   DISTILL=objs: also distil those objects' teachers into a student (run.sh distill: teachers trained on this
#            machine, else slim ones in ~/ckpt-in; DISTILL_ARGS: more train_student arguments)
#   FINETUNE="leap:025_mug leap:025_mug:no_pretrain": also finetune a hand from an object's teacher (run.sh
#            finetune; no_pretrain: the comparison from scratch; FINETUNE_ARGS: more finetune arguments)
#   THEN=s   DISTILL and FINETUNE wait for this call's teachers (OBJS) to stop training and then train for THEN
#            seconds (without THEN they start at once and stop with the teachers: teachers carried in)
#   BENCH_STUDENT=1: also time the student's DAgger update (run.sh bench-student: tools/bench_student.py)
#   CHECK=1: also check the CUDA-graph step (run.sh check: 1024 envs, the mug, against the eager step)
#   LIMIT    seconds this call may use; the rest of it is spent watching. OBJS may be empty (only the evaluation).
# Each job writes to ~/jobs/<name>/ (its run-<name>.tgz and slim checkpoint, rc when done; not ~/out, which on the
# machine is $OUT itself and emptied before every call); watch.sh copies them into $OUT.
# Chain the calls: the machine is given back (and the jobs with it) after 30 s without one.
set -uo pipefail
t0=$(date +%s)
elapsed() { echo $(( $(date +%s) - t0 )); }
: "${LIMIT:?set LIMIT, the seconds this call may use}"
source tools/device/unpack.sh  # the site and an earlier kernel cache
work=$HOME/work
if [ ! -d $work/.devassets ]; then  # a snapshot of the tree and assets for the background jobs (once: later calls
  [ -d .devassets ] || { echo "no .devassets: carry it in the first launch call" >&2; exit 1; }  # add jobs to it)
  mkdir -p $work
  tar cf - --exclude=./.devwheels --exclude=./.devkernels --exclude=./.devnets --exclude=./.devckpt --exclude=./.devslim --exclude=./.git . | tar xf - -C $work
fi
start_job() {  # name, then the run.sh arguments: in its own session, output in ~/bg-<name>.log, rc in ~/jobs/<name>/rc
  local name=$1; shift
  mkdir -p $HOME/jobs/$name && rm -f $HOME/jobs/$name/rc
  # the redirections on the subshell itself: nothing of it may hold this call's output open (the device tool waits
  # for that, so a job holding it would hold the call until the job ends)
  (cd $work && OUT=$HOME/jobs/$name DEVASSETS=$work/.devassets exec setsid nohup bash -c \
    'bash tools/device/run.sh "$@"; echo $? > $OUT/rc' run "$@") > $HOME/bg-$name.log 2>&1 < /dev/null &
  echo "started $name: run.sh $*"
}
stop_at=$(( $(date +%s) + ${STOP_IN:-1200} ))
train_hard=$(( ${STOP_IN:-1200} + ${EVAL_S:-420} ))  # a training job's cap: to its stop, then its evaluation
for spec in ${OBJS:-}; do  # object or object@tag (a second teacher of one object, e.g. a baseline)
  o=${spec%@*}; tag=; [ "$spec" != "$o" ] && tag=${spec#*@}; name=$o${tag:+-$tag}
  init=(); ck=$(ls -v $HOME/ckpt-in/$name-model_*-slim.pt 2>/dev/null | tail -1)
  [ "${INIT:-0}" = 1 ] && [ -n "$ck" ] && init=(--init-from $ck)  # continue an earlier session's run
  extra_var=EXTRA_$(echo "$name" | tr -c 'A-Za-z0-9\n' _); extra=(${!extra_var:-})  # this teacher's own arguments
  TAG=$tag HARD=$train_hard SLIM=1 SAVE=${SAVE:-25} start_job $name teacher $o 600 fresh train+test \
    --eval-episodes ${EPISODES:-512} --no-record --stop-at $stop_at "${init[@]}" "$@" "${extra[@]}"
done
if [ -n "${EVAL_CKPT:-}" ]; then
  mkdir -p $HOME/ckpt-in && cp "$EVAL_CKPT" $HOME/ckpt-in/
  HARD=${EVAL_S:-420} start_job ${EVAL_NAME:-eval} eval ${EVAL_NAME:-eval} $HOME/ckpt-in/$(basename "$EVAL_CKPT") \
    forced_lift,consecutive --hands all --envs-per-hand ${EPISODES:-512} --episodes ${EPISODES:-512}
fi
then_at=; then_stop=$stop_at; then_hard=$train_hard  # when the students and finetunes start, stop, are killed
if [ -n "${THEN:-}" ] && [ -n "${OBJS:-}" ]; then
  then_at=$(( stop_at + 30 )); then_stop=$(( then_at + THEN )); then_hard=$(( THEN + ${EVAL_S:-420} ))
fi
if [ -n "${DISTILL:-}" ]; then  # a student of these objects' teachers (run.sh distill), e.g. "025_mug,054_softball"
  START_AT=$then_at HARD=$then_hard start_job student distill student "$DISTILL" --stop-at $then_stop \
    ${DISTILL_ARGS:-}
fi
for spec in ${FINETUNE:-}; do  # hand:object[:no_pretrain]
  IFS=: read -r hand obj how <<< "$spec"
  name=finetune-$hand-${how:-crossdex}-$obj
  START_AT=$then_at HARD=$then_hard PRETRAINED=$([ "$how" = no_pretrain ] && echo 0 || echo 1) start_job $name \
    finetune $name $hand $obj --stop-at $then_stop ${FINETUNE_ARGS:-}
done
if [ "${BENCH_STUDENT:-0}" = 1 ]; then  # the student's DAgger update by layout and matmul precision (under a minute,
  # while the teachers compile their kernels on the CPU)
  HARD=${EVAL_S:-420} start_job bench-student bench-student --device cuda --steps 10
fi
if [ "${CHECK:-0}" = 1 ]; then  # the CUDA-graph step against the eager one (tools/check_step_graph.py, a JSON)
  HARD=${EVAL_S:-420} start_job step-graph-check check --envs 1024 --steps 48 --object 025_mug
fi
echo "launched: $(elapsed) s; training stops at $(date -u -d @$stop_at +%H:%M:%S) UTC${then_at:+; students and \
finetunes train $(date -u -d @$then_at +%H:%M:%S)-$(date -u -d @$then_stop +%H:%M:%S)}"
WAIT=$(( LIMIT - $(elapsed) )) bash tools/device/watch.sh
