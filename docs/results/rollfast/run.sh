#!/bin/bash
# usage: run.sh TREE TAG OPT   (OPT: opt | zero | default)
TREE=$1; TAG=$2; OPT=$3
mkdir -p /tmp/rfcmp/dirs
cd $TREE && export PYTHONPATH=$PWD/src MUJOCO_GL=egl
case $OPT in
  opt) EXTRA="--set roll_unit=0.2 --set roll_window=500";;
  zero) EXTRA="--set roll_unit=0";;
  *) EXTRA="";;
esac
run() { name=$1; shift
  out=/tmp/rfcmp/${TAG}_${OPT}_${name}.json
  [ -s $out ] && return
  nice -n 10 /work/main/.venv/bin/python -m resadapt run "$@" $EXTRA --controller residual --json --quiet --no-plots --out /tmp/rfcmp/dirs/${TAG}_${OPT}_${name} > $out.tmp 2>/tmp/rfcmp/${TAG}_${OPT}_${name}.err && mv $out.tmp $out
}
run 12kg quadruped --scenario payload-12kg
run nopay quadruped --scenario no-payload
run step quadruped --scenario payload-step
run kalman quadruped --set estimator=kalman --set payload.mass=6
run push quadruped --set push.time=3 --set push.duration=0.1 --set push.force=0,100,0
run delay quadruped --set payload.mass=12 --set delay.sensor=0.002 --set delay.actuation=0.002
run menag quadruped --set plant=menagerie --set payload.mass=8
run hw quadruped --scenario hardware-schedule
run go2 go2 --set payload.mass=8
