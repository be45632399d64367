# What every validation script here shares, sourced with K (the seed) and FIRST (the stretch's first scene)
# set: the directory suffix, the Zen 5 run's final LaND of that seed (M), its training data (DATA), the
# recorded validation drive (REC), and the finetunings' folder (RUNS).
[ "$FIRST" = 302000 ] && SUFFIX= || SUFFIX=_scenes$FIRST
R=/work/repro_wt; N=repro_zen5; PY=/work/main/.venv/bin/python; export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
M=$R/runs/$N/land_seed${K}_next_round/model.safetensors
DATA="$R/data/$N/random $R/data/$N/by_land $R/data/$N/by_bc $R/data/$N/by_kendall $R/data/$N/next_round_seed$K"
REC=/work/main/data/val_table2_10.4km$SUFFIX/seed$K
RUNS=/work/main/runs/val_table2_10.4km$SUFFIX; VALS=/work/main/results/val_table2_10.4km$SUFFIX
# drive CHECKPOINT OUT: evaluate.py's 10.4 km of the stretch, unless OUT/results.json is there already
drive() {
  [ -f $2/results.json ] || $PY /work/main/evaluate.py --sim --policy land=$1 --km 10.4 --seed $FIRST --out $2 \
      --overwrite > /tmp/valogs/eval${SUFFIX}_$(basename $2).log 2>&1
}
# finetune OUT TRAIN_SEED: run.sh's finetuning STEPS:S[:LR] of M on DATA plus REC (and train.py's flags in EXTRA),
# unless OUT has its model
finetune() {
  [ -f $1/model.safetensors ] || $PY /work/main/train.py --data $DATA $REC --init $M --steps $STEPS --batch-size 64 \
      --eval-every $((STEPS / 4)) --seed $2 --colour-jitter 0.2 --newest-share $S ${LR:+--lr $LR} $EXTRA --out $1 \
      --overwrite > /tmp/valogs/train${SUFFIX}_$(basename $1).log 2>&1
}
