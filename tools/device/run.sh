#!/usr/bin/env bash
# GPU-machine driver: run on the machine from the tree root after tools/device/pack.sh and the staging calls.
# usage: [HARD=seconds] bash tools/device/run.sh teacher OBJ MINUTES [fresh|resume] [EVAL_HANDS] [train_teacher args]
#        bash tools/device/run.sh bench [bench_env args...]
# teacher: 8192 envs for MINUTES of training (HARD caps the whole process, evaluation included); results into
# $OUT/results, the newest checkpoint split into 15 MB parts in $OUT/ckpt, events and log in $OUT/bundle.tgz.
set -uo pipefail
export PYTHONPATH=$HOME/site:$PWD/src
D=$PWD/.devassets
export CROSSDEX_ASSETS=$D/assets CROSSDEX_REFERENCE=$D/reference CROSSDEX_CACHE=$HOME/cache CROSSDEX_COMMIT=$(cat $D/commit)
mkdir -p $HOME/cache && cp -rn $D/cache/. $HOME/cache/
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv,noheader
mode=$1; shift
if [ "$mode" = bench ]; then
  python3 tools/bench_env.py --results-dir $OUT/results "$@" 2>&1 | grep -v Warning | tail -40
  exit 0
fi
OBJ=$1; MIN=$2; RES=${3:-fresh}; EH=${4:-train}; shift 4 || shift $#
RUN=$HOME/runs/$OBJ; mkdir -p $RUN $OUT/results
flags=(); [ "$RES" = resume ] && flags+=(--resume)
start=$(date +%s)
timeout ${HARD:-520} python3 -m crossdex.rl.train_teacher --object $OBJ --envs 8192 --iters 100000 --time-limit $MIN --save-interval 50 \
  --run-dir $RUN --results-dir $OUT/results --eval-hands $EH "${flags[@]}" "$@" > $HOME/train-$OBJ-$start.log 2>&1
rc=$?
echo "train rc=$rc wall=$(( $(date +%s) - start )) s"
grep -E "Learning iteration|Success/|Episode_Reward/r_height|Mean reward|Total timesteps|Iteration time|Computation" $HOME/train-$OBJ-$start.log | tail -40
grep -E "Error|error|Traceback|success:|result:|resumed" $HOME/train-$OBJ-$start.log | tail -20
CK=$(ls -v $RUN/model_*.pt 2>/dev/null | tail -1)
if [ -n "$CK" ]; then
  python3 -c "import sys; from crossdex.rl.checkpoint import split_file; print(split_file(sys.argv[1], sys.argv[2]))" $CK $OUT/ckpt
fi
tar czf $OUT/bundle.tgz -C $HOME --exclude='*.pt' runs/$OBJ $(cd $HOME && ls train-$OBJ-*.log)
ls -la $OUT $OUT/*
