#!/bin/bash
# One WiSE-FT drive: usage wise.sh SEED FIRST_SCENE TAG A  (TAG: a finetuning of run.sh, e.g. steps1000_share0.5_lr3e-5)
set -e
K=$1; FIRST=$2; TAG=$3; A=$4
. $(dirname "$0")/env.sh
T=$RUNS/${TAG}_seed$K/model.safetensors
W=$RUNS/wise${A}_${TAG}_seed$K/model.safetensors
V=$VALS/wise${A}_${TAG}_seed$K
[ -f $W ] || $PY /work/main/results/val_table2_10.4km/wise.py $M $T $A $W
drive $W $V
echo done $K $FIRST $TAG $A
