#!/bin/bash
# A soup of Table II finetunings (soup.py) on one validation drive: the run.sh finetuning TAG already on
# disk (training seed SEED) and two more with training seeds SEED+100 and SEED+200, averaged, mixed A of
# the way from the start, driven.  usage: soup.sh SEED FIRST_SCENE STEPS:S[:LR] A
set -e
K=$1; FIRST=$2; C=$3; A=$4
. $(dirname "$0")/env.sh
IFS=: read -r STEPS S LR <<< "$C"; TAG=steps${STEPS}_share${S}${LR:+_lr$LR}
TUNED=$RUNS/${TAG}_seed$K/model.safetensors
for J in 100 200; do
  T=$RUNS/${TAG}_tseed$((K + J))_seed$K
  finetune $T $((K + J))
  TUNED="$TUNED $T/model.safetensors"
done
W=$RUNS/soup3_wise${A}_${TAG}_seed$K/model.safetensors
V=$VALS/soup3_wise${A}_${TAG}_seed$K
[ -f $W ] || $PY /work/main/results/val_table2_10.4km/soup.py $M $A $W $TUNED
drive $W $V
echo done $K $FIRST $TAG $A
