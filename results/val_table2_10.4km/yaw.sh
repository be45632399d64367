#!/bin/bash
# The default finetuning plus --yaw-shift 6 (train.py of commit 814bc60: check it out first), then its WiSE-FT 0.7
# drive (wise.sh). usage: yaw.sh SEED FIRST_SCENE
set -e
K=$1; FIRST=$2
. $(dirname "$0")/env.sh
TAG=steps1000_share0.5_lr3e-5_yaw6
T=$RUNS/${TAG}_seed$K
cd /work/main
[ -f $T/model.safetensors ] || $PY train.py --data $DATA $REC --init $M --steps 1000 --batch-size 64 --eval-every 250 \
    --seed $K --colour-jitter 0.2 --newest-share 0.5 --lr 3e-5 --yaw-shift 6 --out $T --overwrite > /tmp/valogs/train${SUFFIX}_${TAG}_$K.log 2>&1
exec results/val_table2_10.4km/wise.sh $K $FIRST $TAG 0.7
