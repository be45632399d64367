#!/bin/bash
# A finetuning of run.sh (STEPS:S[:LR]) without its own drive, then its WiSE-FT drive (wise.sh):
# usage finetune_and_wise.sh SEED FIRST_SCENE STEPS:S[:LR] A
set -e
K=$1; FIRST=$2; C=$3; A=$4
. $(dirname "$0")/env.sh
IFS=: read -r STEPS S LR <<< "$C"; TAG=steps${STEPS}_share${S}${LR:+_lr$LR}
T=$RUNS/${TAG}_seed$K
finetune $T $K
exec /work/main/results/val_table2_10.4km/wise.sh $K $FIRST $TAG $A
