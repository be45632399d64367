"""The README's stage table, run in order as a user would on a fresh clone: each command as written,
by subprocess, in an empty directory, only its sizes made tiny (SHRINK), so the table cannot name a
step that does not run or an input that no earlier step wrote."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# script -> (flags whose value is replaced, flags appended): the sizes of a quick check, nothing else
SHRINK = {
    "collect.py": ({"--km": "0.1"}, []),
    "train.py": ({"--steps": "30"}, ["--batch-size", "16", "--eval-every", "30"]),
    "plan.py": ({"--km": "0.02"}, ["--num-samples", "64"]),
    "evaluate.py": ({"--km": "0.02"}, ["--num-samples", "64"]),
    "algorithm1.py": ({}, ["--set", "random_km=0.1", "straight_km=0.05", "land_km=0.02", "steps=30",
                           "retrain_steps=10", "eval_km=0.02", "num_samples=64", "batch_size=16"]),
    "reproduce.py": ({}, ["--tiny", "--seeds", "1"]),
}
# what each step leaves for the next ones (or the user) to read
WRITES = {"collect.py": "data/random/meta/info.json", "train.py": "runs/land/model.safetensors",
          "plan.py": "plan.rrd", "evaluate.py": "results/eval/table.md",
          "algorithm1.py": "results/alg1_quick/table.md", "reproduce.py": "results/repro_tiny/table1.md"}


def stage_commands(readme: str) -> list[str]:
    """The `command` column of the table under '## The stages, step by step', in order."""
    section = readme.split("## The stages, step by step", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|") and "`python " in line]
    return [re.search(r"`(python [^`]+)`", row).group(1) for row in rows]


def shrunk(command: str) -> list[str]:
    argv = shlex.split(command)
    assert argv[0] == "python" and argv[1] in SHRINK, f"the stage table runs {argv[1]}: give it a tiny size here"
    replace, extra = SHRINK[argv[1]]
    for flag, value in replace.items():
        assert flag in argv, f"{command}: no {flag} to make tiny"
        argv[argv.index(flag) + 1] = value
    return [sys.executable, str(ROOT / argv[1]), *argv[2:], *extra]


def test_the_table_lists_the_stages_in_order():
    commands = stage_commands((ROOT / "README.md").read_text())
    assert [shlex.split(c)[1] for c in commands] == list(SHRINK)


def test_every_stage_of_the_readme_runs_as_written_in_order(tmp_path):
    for command in stage_commands((ROOT / "README.md").read_text()):
        run = subprocess.run(shrunk(command), cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, f"{command}\n{run.stdout[-2000:]}\n{run.stderr[-3000:]}"
        script = shlex.split(command)[1]
        assert (tmp_path / WRITES[script]).exists(), f"{command} did not write {WRITES[script]}"
