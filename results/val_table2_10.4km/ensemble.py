"""Table II's finetuning as an output-space ensemble: each seed's model before finetuning and a finetuned
one (a run.sh TAG) plan together (land/ensemble.py's EnsemblePlanner): the cost sees the members' mean
P(disengaged) plus D times their spread; with two members D = 1 is the larger of the two, max(P_before,
P_finetuned): avoid what either model fears. Drives the same 10.4 km of validation sidewalk as the others,
with the recorded drive's planner seed, as evaluate.py does.

    /work/main/.venv/bin/python results/val_table2_10.4km/ensemble.py SEED FIRST_SCENE TAG D
"""
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from evaluate import EvaluateConfig, evaluate_policy, write  # noqa: E402
from land.ensemble import EnsemblePlanner, load_members  # noqa: E402
from land.sim import SimRobot  # noqa: E402

seed, first, tag, d = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
suffix = "" if first == 302000 else f"_scenes{first}"
before = f"/work/repro_wt/runs/repro_zen5/land_seed{seed}_next_round/model.safetensors"
runs = Path(__file__).resolve().parents[2] / "runs" / f"val_table2_10.4km{suffix}"
tuned = runs / f"{tag}_seed{seed}" / "model.safetensors"
out = Path(__file__).resolve().parents[1] / f"val_table2_10.4km{suffix}" / f"ens{d:g}_{tag}_seed{seed}"
if (out / "results.json").exists():
    sys.exit(0)
cfg = EvaluateConfig(sim=True, km=10.4, seed=first, out=str(out))
robot = SimRobot(seed=cfg.seed, scene_length=cfg.world.scene_length)
policy = EnsemblePlanner(load_members([before, tuned]), replace(cfg.planner, seed=cfg.seed, disagreement=d))
write([evaluate_policy(f"ensemble D={d:g}", str(tuned), robot, policy, cfg.km)], out, f"ensemble D={d:g} of {tag}")
