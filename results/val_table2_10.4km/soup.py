"""A model soup of Table II finetunings (Wortsman et al. 2022, "Model soups"): the mean, weight by
weight, of several finetunings from the same start that differ only in their training seed (the
batches drawn and the colour jitter), then WiSE-FT's mix with the start as train.py --wise A makes it.
What the finetunings share (the places in the new run) stays; what one seed's batches alone put in
(its false alarms elsewhere) is averaged down. Writes a checkpoint evaluate.py drives.

    python results/val_table2_10.4km/soup.py BEFORE A OUT FINETUNED ...
"""
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.model import ModelConfig, load, save  # noqa: E402
from train import interpolate  # noqa: E402

before_path, share, out, tuned_paths = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4:]
start = load(before_path, "land")[0].state_dict()
soup, meta = load(tuned_paths[0], "land")
others = [load(p, "land")[0].state_dict() for p in tuned_paths[1:]]
for name, value in soup.state_dict().items():
    if value.is_floating_point():  # BatchNorm's counters: the first finetuning's
        value.copy_(torch.stack([value] + [o[name] for o in others]).mean(0))
interpolate(soup, start, share)
train_config = dict(meta["train_config"], wise=share, wise_from=before_path, soup_of=tuned_paths)
save(out, soup, "land", ModelConfig(**meta["model_config"]), train_config, meta.get("metrics"))
