#!/bin/bash
# One WiSE-FT drive: usage wise.sh SEED FIRST_SCENE TAG A  (TAG: a finetuning of run.sh, e.g. steps1000_share0.5_lr3e-5)
set -e
K=$1; FIRST=$2; TAG=$3; A=$4
. $(dirname "$0")/env.sh
T=$RUNS/${TAG}_seed$K/model.safetensors
W=$RUNS/wise${A}_${TAG}_seed$K/model.safetensors
V=/work/main/results/val_table2_10.4km$SUFFIX/wise${A}_${TAG}_seed$K
[ -f $W ] || $PY /work/main/results/val_table2_10.4km/wise.py $M $T $A $W
[ -f $V/results.json ] || $PY /work/main/evaluate.py --sim --policy land=$W --km 10.4 --seed $FIRST --out $V --overwrite \
    > /tmp/valogs/wise${SUFFIX}_${A}_${TAG}_$K.log 2>&1
echo done $K $FIRST $TAG $A
