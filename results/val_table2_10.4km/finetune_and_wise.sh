#!/bin/bash
# A finetuning of run.sh (STEPS:S[:LR]) without its own drive, then its WiSE-FT drive (wise.sh):
# usage finetune_and_wise.sh SEED FIRST_SCENE STEPS:S[:LR] A
set -e
K=$1; FIRST=$2; C=$3; A=$4
. $(dirname "$0")/env.sh
IFS=: read -r STEPS S LR <<< "$C"; TAG=steps${STEPS}_share${S}${LR:+_lr$LR}
T=$RUNS/${TAG}_seed$K
[ -f $T/model.safetensors ] || $PY /work/main/train.py --data $DATA $REC --init $M --steps $STEPS --batch-size 64 \
    --eval-every $((STEPS / 4)) --seed $K --colour-jitter 0.2 --newest-share $S ${LR:+--lr $LR} --out $T --overwrite \
    > /tmp/valogs/train${SUFFIX}_$(basename $T).log 2>&1
exec /work/main/results/val_table2_10.4km/wise.sh $K $FIRST $TAG $A
