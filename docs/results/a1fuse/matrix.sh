#!/bin/bash
# The behaviour matrix of docs/results/a1fuse.md, one run each of TREE into OUTDIR:
#   docs/results/a1fuse/matrix.sh /work/wt/ref-e3312 /tmp/ref; ... matrix.sh /work/wt/a1fuse /tmp/new
#   docs/results/a1fuse/compare.sh /tmp/ref /tmp/new
TREE=$1; OUT=$2; mkdir -p $OUT
export PYTHONPATH=$TREE/src MUJOCO_GL=egl
PY=/work/main/.venv/bin/python
run() { name=$1; shift; nice -n 10 $PY -m resadapt run "$@" --out $OUT/$name --json --quiet --no-plots > $OUT/$name.json 2> $OUT/$name.err; echo "$name rc=$?"; }
run default quadruped --controller residual
run p12 quadruped --controller residual --scenario payload-12kg
run p12_roll0 quadruped --controller residual --scenario payload-12kg --set roll_unit=0
run p12_linear quadruped --controller residual --scenario payload-12kg --set learn=linear
run p12_kalman quadruped --controller residual --scenario payload-12kg --set estimator=kalman
run p12_menagerie quadruped --controller residual --scenario payload-12kg --set plant=menagerie
run go2 go2 --controller residual
run go2_p8 go2 --controller residual --scenario payload-8kg
run p12_faults quadruped --controller residual --scenario payload-12kg --set faults.dropout_rate=0.05 --set faults.sensor_nan_rate=0.02
run p12_delay quadruped --controller residual --scenario payload-12kg --set delay.sensor=0.002 --set delay.actuation=0.002
run push quadruped --controller residual --set push.force=0,80,0
run step quadruped --controller residual --scenario payload-step
run nominal quadruped --controller nominal
run nominal_p6 quadruped --controller nominal --scenario payload-6kg
run l1_p6 quadruped --controller l1 --scenario payload-6kg
run integral_p12 quadruped --controller integral --scenario payload-12kg
run oracle_p12 quadruped --controller oracle --scenario payload-12kg
run hardware quadruped --controller residual --scenario hardware-schedule
run prof_p12 quadruped --controller residual --scenario payload-12kg --set profile=true
run prof_go2 go2 --controller residual --set profile=true
run kalman_diff quadruped --controller residual --scenario payload-6kg --set estimator=kalman --set label_source=difference
run delay_match quadruped --controller residual --scenario payload-12kg --set delay.sensor=0.002 --set delay.actuation=0.002 --set delay.match_input=true
