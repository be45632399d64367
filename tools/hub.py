"""The Hugging Face Hub: push a finished dataset on its own, push a checkpoint with a model card, pull one.

    python tools/hub.py push-dataset data/random USER/land-sidewalk-random
    python tools/hub.py push-checkpoint runs/land/model.safetensors USER/land-sidewalk
    python tools/hub.py pull USER/land-sidewalk --out runs/from_hub/model.safetensors
    python evaluate.py --sim --policy land=hub:USER/land-sidewalk     # or load it by Hub id directly

A checkpoint (land, bc or kendall, from train.py) goes up as model.safetensors, its metadata intact,
with a README.md model card written from that metadata. Everything is checked before anything is
sent (a damaged dataset or checkpoint is refused); without a network or a token (HF_HUB_OFFLINE=1,
say) each command fails with one line and exit status 1, and leaves the local files as they were.
LeRobot policies have their own: lerobot-train --policy.repo_id=USER/NAME pushes them.
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

from land import flags
from land.data import CARD, DatasetError, load, push_to_hub
from land.model import CheckpointError, load_state
from land.policies import HUB, fetch, one_line

METHODS = {"land": "LaND's disengagement model f(o_t, a_t:t+H) -> P(disengaged at t..t+H) (eq. 1), driven by its "
                   "MPC planner (eqs. 2-3)",
           "bc": "behavioural cloning of the recorded heading changes (the paper's baseline)",
           "kendall": "Kendall et al.'s baseline (distance until disengagement as the return)"}


class HubError(Exception):
    """The Hub refused or could not be reached: one line."""


def model_card(meta: dict, repo_id: str) -> str:
    """A README.md for a checkpoint, from its own metadata."""
    train, metrics = meta.get("train_config", {}), meta.get("metrics", {})
    rows = "\n".join(f"| {k} | {f'{v:.4g}' if isinstance(v, float) else v} |" for k, v in sorted(metrics.items())
                     if not isinstance(v, (dict, list)))
    return f"""---
license: {CARD["license"]}
tags: [LaND, robotics, navigation, disengagement]
pipeline_tag: robotics
---
# {repo_id}: a {meta["method"]} checkpoint of the LaND reproduction

{METHODS.get(meta["method"], meta["method"])}, trained by train.py of the reproduction of
[LaND: Learning to Navigate from Disengagements]({CARD["paper"]}) (Kahn, Abbeel, Levine, 2020):
a 96x192 RGB camera image in, heading changes of a sidewalk robot out, learned from where people
disengaged autonomy.

    python evaluate.py --sim --policy {meta["method"]}=hub:{repo_id}
    python tools/hub.py pull {repo_id} --out runs/{repo_id.split("/")[-1]}/model.safetensors

One safetensors file: the weights and, in its metadata `land`, the checkpoint schema {meta["schema"]},
the method, the model and training configuration and the sha256 of the weights (checked on load).

| metric | value |
|---|---|
{rows or "| (none recorded) | |"}

Training configuration:

```json
{json.dumps(train, indent=1, default=str)}
```

```bibtex
{CARD["citation_bibtex"]}
```
"""


def push_checkpoint(path: str, repo_id: str, private: bool = False) -> str:
    meta, _ = load_state(path)  # intact and finite, or a CheckpointError: nothing is sent
    card = model_card(meta, repo_id)
    from huggingface_hub import HfApi

    api = HfApi()
    try:
        api.create_repo(repo_id, private=private, exist_ok=True)
        api.upload_file(path_or_fileobj=str(path), path_in_repo="model.safetensors", repo_id=repo_id,
                        commit_message=f"{meta['method']} checkpoint")
        api.upload_file(path_or_fileobj=card.encode(), path_in_repo="README.md", repo_id=repo_id,
                        commit_message="model card")
    except Exception as e:  # no token, no network, no permission
        raise HubError(f"push to {repo_id} failed ({one_line(e)}); the checkpoint is unchanged at {path}") from None
    return f"https://huggingface.co/{repo_id}"


def pull(repo_id: str, out: str, overwrite: bool = False) -> str:
    """Download a pushed checkpoint to `out`, where train.py's loaders (and --checkpoint) take it."""
    if Path(out).exists() and not overwrite:  # a local training run is never replaced unasked
        raise HubError(f"{out} exists: pass --overwrite to replace it, or choose another --out")
    cached = fetch(HUB + repo_id)  # CheckpointError offline (unless cached), for no such repo ...
    load_state(cached)  # what came down is a LaND checkpoint, intact
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(cached, out)
    return out


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=flags.Parser)
    d = sub.add_parser("push-dataset", help="upload a finished dataset (collect.py's --out) with its card")
    d.add_argument("dataset", help="the dataset directory")
    d.add_argument("repo_id", help="USER/NAME of the Hub dataset repository")
    c = sub.add_parser("push-checkpoint", help="upload a train.py checkpoint with a generated model card")
    c.add_argument("checkpoint", help="the .safetensors file (runs/NAME/model.safetensors)")
    c.add_argument("repo_id", help="USER/NAME of the Hub model repository")
    for s in (d, c):
        s.add_argument("--private", action="store_true", help="make a new repository private")
    g = sub.add_parser("pull", help="download a pushed checkpoint to a local file")
    g.add_argument("repo_id", help="USER/NAME of the Hub model repository")
    g.add_argument("--out", help="where to write it (default runs/NAME/model.safetensors)")
    g.add_argument("--overwrite", action="store_true", help="replace a file already at --out (refused otherwise)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.command == "push-dataset":
            load([args.dataset], images=False)  # a damaged dataset is refused before anything is sent
            push_to_hub(args.dataset, args.repo_id, private=args.private)
            print(f"pushed {args.dataset} to https://huggingface.co/datasets/{args.repo_id}")
        elif args.command == "push-checkpoint":
            print(f"pushed {args.checkpoint} to {push_checkpoint(args.checkpoint, args.repo_id, args.private)}")
        else:
            out = args.out or f"runs/{args.repo_id.split('/')[-1]}/model.safetensors"
            print(f"pulled {args.repo_id} to {pull(args.repo_id, out, args.overwrite)}")
    except (DatasetError, CheckpointError, HubError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
