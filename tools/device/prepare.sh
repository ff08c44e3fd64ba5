#!/usr/bin/env bash
# Build, on a bare checkout, everything a GPU-machine session needs, then pack it (tools/device/pack.sh):
# the virtual environment, the six retarget nets, the objects OBJS (default: the five ablation objects), start-state
# banks for START_OBJS (default: the same five, for the recipe's teachers; all four stages: crossdex.envs.start_states)
# and the staged wheels. Each step is skipped
# when its output exists, so a second run only packs again.
# usage: [OBJS="025_mug 031_spoon"] [START_OBJS="025_mug"] [OBJECTIVES="dexpilot position vector"]
#          [KS="1 3 18 36 45"] [CAPTURE_<obj>="capture_start_states args"] bash tools/device/prepare.sh
# (CAPTURE_<obj>: that object's capture arguments, the name with every character but letters and digits as _, e.g.
#  CAPTURE_006_mustard_bottle="--approach side --set-backs 0.0,0.03,0.06 --scene cone=elliptic"; docs/training.md)
# (KS: the k ablation's DexPilot nets, packed into .devnets/, which takes staging calls of its own: pack.sh)
# (OBJECTIVES: whose retarget nets, 2-2.5 min each on the CPU; with all three .devassets is ~48 MB, too much to carry
#  beside the last wheel part: copy .devwheels/x3 to ~/stage in a call of its own, as x1 and x2)
# (CPU, 2 cores: about 10 min for the nets, 20 s for the five objects, 5 min per start-state bank, 3 min to pack:
#  some 45 min on a bare checkout)
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
py=.venv/bin/python
make setup
objs="${OBJS:-ycb5}"  # names or a set (crossdex.objects.catalog), resolved by build_objects.py and pack.sh
start_objs="${START_OBJS:-$($py -c "import sys; from crossdex.objects.catalog import resolve_objects
print(*resolve_objects(sys.argv[1].replace(' ', ',')))" "$objs")}"  # default: every object packed
# what is missing, by the project's own registry and file names (net_paths, start_states_path)
missing_nets() {  # K OBJECTIVE: the hands without that net, comma-separated
  $py -c "import sys; from crossdex.hands import resolve_hands; from crossdex.retarget.network import net_paths
print(','.join(h for h in resolve_hands('all') if not net_paths(h, int(sys.argv[1]), sys.argv[2])[0].exists()))" "$@"
}
for net in $(for o in ${OBJECTIVES:-dexpilot}; do echo 9:$o; done; for k in ${KS:-}; do echo $k:dexpilot; done); do
  k=${net%%:*} objective=${net#*:}; hands=$(missing_nets $k $objective)
  if [ -n "$hands" ]; then
    $py -m crossdex.retarget.cli --hand "$hands" --k $k --objective $objective --samples 10000 --workers 2 --no-result
  fi
done
$py tools/build_objects.py --objects "$(echo $objs | tr ' ' ,)" --jobs 1 --out "$(mktemp -d)"
for o in $start_objs; do
  if $py -c "import sys; from crossdex.hands import resolve_hands; from crossdex.envs.start_states import \
start_states_path; sys.exit(any(not start_states_path(sys.argv[1], h).exists() for h in resolve_hands('train')))" "$o"
  then continue; fi
  capture_var=CAPTURE_$(echo "$o" | tr -c 'A-Za-z0-9\n' _); capture=(${!capture_var:-})
  $py tools/capture_start_states.py --object "$o" --hands train --copies 4 --rounds 3 \
    --stages reach,approach,pregrasp,grasp --device cpu "${capture[@]}"
done
ls .devwheels/p*/part.* > /dev/null 2>&1 || bash ../shared/device/stage-wheels.sh > /dev/null
bash tools/device/pack.sh "$objs"
