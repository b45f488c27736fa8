#!/bin/bash
# Each run of two matrix.sh output folders: summaries (/work/wt/cmpsum.py: timing keys
# ignored) and series.npz (cmpnpz.py: every array equal, NaN = NaN, timing channels aside).
#   docs/results/a1fuse/compare.sh REF_OUT NEW_OUT
here=$(dirname "$0"); py=${PYTHON:-/work/main/.venv/bin/python}
for f in "$1"/*.json; do
  n=$(basename "$f" .json)
  printf "%-14s summary %s  series %s\n" "$n" "$(python3 /work/wt/cmpsum.py "$1/$n.json" "$2/$n.json")" \
    "$("$py" "$here/cmpnpz.py" "$1/$n/series.npz" "$2/$n/series.npz")"
done
