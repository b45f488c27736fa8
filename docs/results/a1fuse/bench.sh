#!/bin/bash
# resadapt bench --json, the reference tree (REF, e3312db) and this tree (NEW) alternating,
# ROUNDS rounds; each report's last line into OUT/{ref,new}-ROUND.json, a log of start/end
# times and load averages in OUT/log.
#   REF=/work/wt/ref-e3312 NEW=/work/wt/a1fuse docs/results/a1fuse/bench.sh OUT [ROUNDS]
out=${1:-/tmp/a1fuse-bench}
rounds=${2:-3}
ref=${REF:-/work/wt/ref-e3312}
new=${NEW:-/work/wt/a1fuse}
py=${PYTHON:-/work/main/.venv/bin/python}
mkdir -p "$out" && cd "$out" || exit 1
for r in $(seq "$rounds"); do
  for t in ref new; do
    if [ $t = ref ]; then src=$ref/src; else src=$new/src; fi
    date -u +"%H:%M:%S start $t $r (load $(cut -d' ' -f1-3 /proc/loadavg))" >> log
    PYTHONPATH=$src MUJOCO_GL=egl nice -n 10 "$py" -m resadapt bench --json 2> $t-$r.err \
      | tail -1 > $t-$r.json
    date -u +"%H:%M:%S end $t $r (load $(cut -d' ' -f1-3 /proc/loadavg))" >> log
  done
done
