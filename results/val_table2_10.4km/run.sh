#!/bin/bash
# Table II's finetuning on 10.4 km of validation sidewalks (scenes 302000 on): each seed's final LaND of the
# Zen 5 run drives KM (recorded), is finetuned STEPS steps of 64 (jitter 0.2) on everything plus that run with
# --newest-share S (and --lr LR where a config gives a third field), and drives the same KM again. Run from
# /work/main.  usage: run.sh SEED "STEPS:S[:LR] ..." KM [FIRST_SCENE]  (default 302000; another gets its own
# directories, ..._scenesFIRST_SCENE)
set -e
K=$1; CONFIGS=$2; KM=$3; FIRST=${4:-302000}; [ "$FIRST" = 302000 ] && SUFFIX= || SUFFIX=_scenes$FIRST
R=/work/repro_wt; N=repro_zen5; V=/work/main/results/val_table2_${KM}km$SUFFIX; PY=/work/main/.venv/bin/python
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
M=$R/runs/$N/land_seed${K}_next_round/model.safetensors
DATA="$R/data/$N/random $R/data/$N/by_land $R/data/$N/by_bc $R/data/$N/by_kendall $R/data/$N/next_round_seed$K"
REC=/work/main/data/val_table2_${KM}km$SUFFIX/seed$K
mkdir -p $V /tmp/valogs
[ -d $REC ] || $PY collect.py --sim --policy land=$M --km $KM --seed $FIRST --out $REC > /tmp/valogs/collect_${KM}${SUFFIX}_$K.log 2>&1
for C in $CONFIGS; do
  IFS=: read -r STEPS S LR <<< "$C"; TAG=steps${STEPS}_share${S}${LR:+_lr$LR}
  T=/work/main/runs/val_table2_${KM}km$SUFFIX/${TAG}_seed$K
  [ -f $T/model.safetensors ] || $PY train.py --data $DATA $REC --init $M --steps $STEPS --batch-size 64 \
      --eval-every $((STEPS / 4)) --seed $K --colour-jitter 0.2 --newest-share $S ${LR:+--lr $LR} --out $T --overwrite > /tmp/valogs/train${SUFFIX}_$(basename $T).log 2>&1
  [ -f $V/${TAG}_seed$K/results.json ] || $PY evaluate.py --sim --policy land=$T/model.safetensors \
      --km $KM --seed $FIRST --out $V/${TAG}_seed$K --overwrite > /tmp/valogs/eval${SUFFIX}_$(basename $T).log 2>&1
done
echo done seed $K
