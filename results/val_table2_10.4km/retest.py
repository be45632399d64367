"""Test-retest of Table II's places: each seed's model before finetuning (repro_zen5's final LaND)
drives the same 10.4 km of validation sidewalk again, with other planner noise (the world's own
randomness, the person's put-back included, is the scenes' and so the same). Which of the recorded
drive's failure places recur, and how many are new, when nothing was learned in between?

    /work/main/.venv/bin/python results/val_table2_10.4km/retest.py SEED [FIRST_SCENE] [PLANNER_SEED]
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from evaluate import EvaluateConfig, evaluate_policy, prepare, write  # noqa: E402

seed = int(sys.argv[1])
first = int(sys.argv[2]) if len(sys.argv) > 2 else 302000
noise = int(sys.argv[3]) if len(sys.argv) > 3 else 1
model = f"/work/repro_wt/runs/repro_zen5/land_seed{seed}_next_round/model.safetensors"
suffix = "" if first == 302000 else f"_scenes{first}"
out = Path(__file__).resolve().parents[1] / f"val_table2_10.4km{suffix}" / f"retest_noise{noise}_seed{seed}"
cfg = EvaluateConfig(sim=True, policy=[f"land={model}"], km=10.4, seed=first, out=str(out))
name, checkpoint, robot, policy = prepare(cfg.policy[0], cfg)
policy.generator.manual_seed(noise * 1_000_003 + first)  # the recorded drive's was first itself
write([evaluate_policy(name, checkpoint, robot, policy, cfg.km)], out, f"retest, planner noise {noise}")
