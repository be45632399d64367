"""Weight-space interpolation of Table II's finetuning (WiSE-FT, Wortsman et al. 2022) from two
checkpoints on disk, the same mix as train.py --wise A makes at the end of a finetuning: (1 - A) x
before + A x finetuned, BatchNorm's counters the finetuned model's. Writes a checkpoint evaluate.py
drives. (The drives in docs/results.md were made with this script's first version, which wrote the mix
as (1 - A) * before + A * finetuned: the same weights to float rounding, at most 6e-8 apart for
seed 0.)

    python results/val_table2_10.4km/wise.py BEFORE FINETUNED A OUT
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.model import ModelConfig, load, save  # noqa: E402
from train import interpolate  # noqa: E402

before_path, tuned_path, share, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
start = load(before_path, "land")[0].state_dict()
tuned, meta = load(tuned_path, "land")
interpolate(tuned, start, share)
train_config = dict(meta["train_config"], wise=share, wise_from=before_path)
save(out, tuned, "land", ModelConfig(**meta["model_config"]), train_config, meta.get("metrics"))
