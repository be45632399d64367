#!/bin/bash
# The default finetuning with parts of the model kept as they start (train.py --freeze PARTS of commit f7147bf:
# check it out first), then its WiSE-FT drive (wise.sh).
# usage: freeze.sh SEED FIRST_SCENE A PART...  (e.g. encoder; action_embedding lstm output_head)
set -e
K=$1; FIRST=$2; A=$3; shift 3
. $(dirname "$0")/env.sh
PARTS=$(IFS=+; echo "$*")
STEPS=1000 S=0.5 LR=3e-5 EXTRA="--freeze $*" TAG=steps1000_share0.5_lr3e-5_freeze-$PARTS
finetune $RUNS/${TAG}_seed$K $K
exec /work/main/results/val_table2_10.4km/wise.sh $K $FIRST $TAG $A
