#!/bin/bash
# The biped's residual runs (default 20 s) on the reference tree and this tree, profiling off,
# profile=true and profile=phases: summaries and series.npz into OUT/TAG{.json,/}; compare with
#   python3 /work/wt/cmpsum.py OUT/ref-S.json OUT/TAG-S.json   (and the series, see phasetime.md)
out=${1:-/tmp/phasetime-ident}
ref=${REF:-/work/wt/ref-e3312}
new=${NEW:-/work/wt/phasetime}
py=${PYTHON:-/work/main/.venv/bin/python}
rm -rf "$out"; mkdir -p "$out"
run() { # tree tag scenario extra...
  local tree=$1 tag=$2 scen=$3; shift 3
  PYTHONPATH=$tree/src MUJOCO_GL=egl nice -n 10 "$py" -m resadapt run biped \
    --controller residual --scenario $scen "$@" --json --quiet --no-plots --out "$out/$tag" \
    | tail -1 > "$out/$tag.json"
}
for scen in nominal mass2x; do
  run "$ref" ref-$scen $scen
  run "$ref" refprof-$scen $scen --set profile=true
  run "$new" new-$scen $scen
  run "$new" newprof-$scen $scen --set profile=true
  run "$new" newphases-$scen $scen --set profile=phases
done
