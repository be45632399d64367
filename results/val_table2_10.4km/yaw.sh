#!/bin/bash
# The default finetuning plus --yaw-shift 6 (train.py of commit 814bc60: check it out first), then its WiSE-FT 0.7
# drive (wise.sh). usage: yaw.sh SEED FIRST_SCENE
set -e
K=$1; FIRST=$2; [ "$FIRST" = 302000 ] && SUFFIX= || SUFFIX=_scenes$FIRST
R=/work/repro_wt; N=repro_zen5; PY=/work/main/.venv/bin/python; export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
TAG=steps1000_share0.5_lr3e-5_yaw6
M=$R/runs/$N/land_seed${K}_next_round/model.safetensors
DATA="$R/data/$N/random $R/data/$N/by_land $R/data/$N/by_bc $R/data/$N/by_kendall $R/data/$N/next_round_seed$K"
REC=/work/main/data/val_table2_10.4km$SUFFIX/seed$K
T=/work/main/runs/val_table2_10.4km$SUFFIX/${TAG}_seed$K
cd /work/main
[ -f $T/model.safetensors ] || $PY train.py --data $DATA $REC --init $M --steps 1000 --batch-size 64 --eval-every 250 \
    --seed $K --colour-jitter 0.2 --newest-share 0.5 --lr 3e-5 --yaw-shift 6 --out $T --overwrite > /tmp/valogs/train${SUFFIX}_${TAG}_$K.log 2>&1
exec results/val_table2_10.4km/wise.sh $K $FIRST $TAG 0.7
