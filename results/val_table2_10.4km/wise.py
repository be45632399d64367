"""Weight-space interpolation of Table II's finetuning (WiSE-FT, Wortsman et al. 2022): the model
(1 - A) * before + A * finetuned, from two checkpoints of the same architecture and initialisation;
BatchNorm's counters are the finetuned model's. Writes a checkpoint evaluate.py drives.

    python results/val_table2_10.4km/wise.py BEFORE FINETUNED A OUT
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.model import ModelConfig, load, save  # noqa: E402

before_path, tuned_path, share, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
before, _ = load(before_path, "land")
tuned, meta = load(tuned_path, "land")
start = before.state_dict()
mixed = {k: (1 - share) * start[k] + share * v if v.is_floating_point() else v for k, v in tuned.state_dict().items()}
tuned.load_state_dict(mixed)
train_config = dict(meta["train_config"], wise=share, wise_from=before_path)
save(out, tuned, "land", ModelConfig(**meta["model_config"]), train_config, meta.get("metrics"))
