#!/bin/bash
# The default finetuning with the encoder kept as it starts (train.py --freeze-encoder), then its WiSE-FT drive
# (wise.sh). usage: freeze.sh SEED FIRST_SCENE A
set -e
K=$1; FIRST=$2; A=$3
. $(dirname "$0")/env.sh
STEPS=1000 S=0.5 LR=3e-5 EXTRA=--freeze-encoder TAG=steps1000_share0.5_lr3e-5_frozen
finetune $RUNS/${TAG}_seed$K $K
exec /work/main/results/val_table2_10.4km/wise.sh $K $FIRST $TAG $A
