#!/bin/bash
# interleaved rounds: ref default, ref opt-in (Python split), mine default (compiled split), mine roll_unit=0
for round in 1 2 3; do
  for cfg in "ref|/work/wt/ref-b0899ee|" "refopt|/work/wt/ref-b0899ee|roll_unit=0.2 roll_window=500" "mine|/work/wt/rollfast|" "minezero|/work/wt/rollfast|roll_unit=0"; do
    IFS='|' read tag tree over <<< "$cfg"
    cd $tree && export PYTHONPATH=$PWD/src MUJOCO_GL=egl
    echo "$round $tag $(/work/main/.venv/bin/python docs/results/rollfast/bench_one.py $over 2>/dev/null | tail -1)"
  done
done
