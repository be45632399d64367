"""Scaling out: train.py data-parallel under `accelerate launch` (two CPU processes over gloo), bf16,
reproduce.py --jobs, and benchmarks/gpu.py's CPU check."""

import contextlib
import json
import os
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

import reproduce
import train
from land import model as M
from land import stages
from tests.conftest import ROOT


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # what accelerate launch sets: every run alike
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900, **kw)


def _accelerate(processes: int) -> list[str]:
    launch = [sys.executable, "-m", "accelerate.commands.launch", "--num_processes", str(processes),
              "--num_machines", "1", "--mixed_precision", "no", "--dynamo_backend", "no"]
    # --multi_gpu starts the processes through torchrun, which on a machine without GPUs gives gloo on
    # the CPU; accelerate's --cpu with several processes expects mpirun
    return launch + (["--multi_gpu", "--main_process_port", str(_free_port())] if processes > 1 else ["--cpu"])


def test_two_processes_agree_learn_and_only_the_first_writes(small_dataset, tmp_path):
    argv = ["train.py", "--data", str(small_dataset), "--steps", "100", "--batch-size", "16", "--lr", "1e-3",
            "--eval-every", "100", "--holdout", "0.25", "--device", "cpu"]
    two = _run(_accelerate(2) + argv + ["--out", str(tmp_path / "two")])
    assert two.returncode == 0, two.stderr[-2000:]
    meta = M.read_metadata(tmp_path / "two" / "model.safetensors")
    assert meta["metrics"]["processes"] == 2
    assert meta["metrics"]["replicas_max_difference"] == 0.0  # both replicas hold the same weights
    log = [json.loads(line) for line in (tmp_path / "two" / "log.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in log if "loss" in r]
    assert len(losses) == 2 and losses[-1] < losses[0]  # the loss falls
    assert sorted(p.name for p in (tmp_path / "two").iterdir()) == sorted(train.RUN_FILES)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two"]  # the second process wrote nothing

    plain = _run([sys.executable] + argv + ["--out", str(tmp_path / "plain")])
    one = _run(_accelerate(1) + argv + ["--out", str(tmp_path / "one")])
    assert plain.returncode == 0 and one.returncode == 0, (plain.stderr[-2000:], one.stderr[-2000:])
    weights = {name: load_file(str(tmp_path / name / "model.safetensors")) for name in ("plain", "one", "two")}
    same = lambda a, b: all(torch.equal(weights[a][k], weights[b][k]) for k in weights[a])
    assert same("plain", "one")  # one process under the launcher: train.py as run plainly, bit for bit
    assert not same("plain", "two")  # the second process's batches counted


def test_kendall_is_refused_under_a_launcher(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert train.main(["--method", "kendall", "--data", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "kendall trains in one process" in err and "\n" not in err


def test_bf16_only_where_asked_or_on_a_gpu(small_dataset, tmp_path):
    assert isinstance(train.autocast(train.TrainConfig(), "cpu"), contextlib.nullcontext)  # the CPU default: fp32
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "CUDA is not available": built, not entered
        assert train.autocast(train.TrainConfig(), "cuda").fast_dtype == torch.bfloat16
    assert train.main(["--data", str(small_dataset), "--steps", "10", "--batch-size", "8", "--eval-every", "10",
                       "--precision", "bf16", "--device", "cpu", "--out", str(tmp_path / "bf16")]) == 0
    meta = M.read_metadata(tmp_path / "bf16" / "model.safetensors")
    assert np.isfinite(meta["metrics"]["holdout_loss"]) and meta["train_config"]["precision"] == "bf16"
    with pytest.raises(SystemExit) as e:
        train.parse_args(["--data", "x", "--precision", "fp16"])
    assert e.value.code == 2


def test_reproduce_jobs_runs_independent_stages_in_workers(tmp_path):
    """Two evaluations in two spawned workers give what they give in turn in this process; a failed
    stage in a worker stops the run."""
    def chains(where):
        return [[(reproduce.evaluate_config(["straight"], 0.03, seed, where / f"s{seed}", reproduce.TINY),
                  where / f"s{seed}" / "results.json")] for seed in (100_000, 100_001)]

    stages.run_chains(chains(tmp_path / "serial"), fresh=False, jobs=1)
    stages.run_chains(chains(tmp_path / "parallel"), fresh=False, jobs=2)
    for seed in ("s100000", "s100001"):
        a, b = (json.loads((tmp_path / k / seed / "results.json").read_text()) for k in ("serial", "parallel"))
        assert a == b and a[0]["distance_m"] > 0
    bad = chains(tmp_path / "bad")
    bad[1][0][0].km = float("nan")
    with pytest.raises(SystemExit, match="evaluate.py: error: --km must be positive and finite, not nan") as e:
        # the config's own check, in the worker
        stages.run_chains(bad, fresh=False, jobs=2)
    assert e.value.code not in (0, None)
    with pytest.raises(SystemExit):
        reproduce.main(["--tiny", "--jobs", "0", "--root", str(tmp_path)])


def test_a_stage_runs_only_once_the_stages_it_needs_have_finished(tmp_path):
    """run_graph: a training listed before the collection it needs still runs after it (in turn, and in
    two workers, where an independent evaluation fills the other); tasks that need each other are refused
    before any runs."""
    def graph(where):
        data, model = where / "data", where / "land" / "model.safetensors"
        return [stages.Task(reproduce.train_config("land", [str(data)], model.parent, reproduce.TINY, seed=0), model,
                            (data,)),
                stages.Task(reproduce.collect_config("random", 0.05, 1000, data, reproduce.TINY), data),
                stages.Task(reproduce.evaluate_config(["straight"], 0.03, 100_000, where / "s", reproduce.TINY),
                            where / "s" / "results.json")]

    serial = graph(tmp_path / "serial")
    assert list(stages.run_graph(serial, fresh=False, jobs=1)) == [serial[1].output, serial[0].output, serial[2].output]
    parallel = graph(tmp_path / "parallel")
    seconds = stages.run_graph(parallel, fresh=False, jobs=2)
    assert set(seconds) == {t.output for t in parallel} and all(t.output.exists() for t in parallel)
    assert all(s > 0 for s in seconds.values())  # each ran (a finished one is skipped: 0 s)
    assert set(stages.run_graph(parallel, fresh=False, jobs=2).values()) == {0.0}
    a, b = tmp_path / "a", tmp_path / "b"
    stage = reproduce.collect_config("random", 0.05, 1000, a, reproduce.TINY)
    with pytest.raises(ValueError, match="tasks that need each other"):
        stages.run_graph([stages.Task(stage, a, (b,)), stages.Task(stage, b, (a,))], fresh=False, jobs=2)
    assert not a.exists() and not b.exists()


def test_the_gpu_benchmark_refuses_without_cuda_and_runs_tiny_on_the_cpu():
    if not torch.cuda.is_available():
        refused = _run([sys.executable, "benchmarks/gpu.py"])
        assert refused.returncode == 1 and "no CUDA device" in refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1
    tiny = _run([sys.executable, "benchmarks/gpu.py", "--device", "cpu", "--tiny"])
    assert tiny.returncode == 0, tiny.stderr[-2000:]
    for what in ("training small_cnn, batch 32, bf16", "training small_cnn, batch 32, fp32", "100,000 steps",
                 "planning step (small_cnn, N = 256"):
        assert what in tiny.stdout


def test_a_killed_worker_stops_the_run_in_one_line_and_keeps_every_finished_stage(tmp_path):
    """A worker of reproduce.py --jobs 2 killed (as the OOM killer does, SIGKILL): one line, a non-zero
    exit, every finished stage still marked done and the stages that were running not, so the same
    command goes on from them."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "reproduce.py", "--tiny", "--jobs", "2", "--root", str(tmp_path)],
                            cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    data = tmp_path / "data" / "repro_tiny"

    def workers() -> list[int]:
        found = []
        for child in open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split():
            with contextlib.suppress(OSError):
                if b"spawn_main" in open(f"/proc/{child}/cmdline", "rb").read():
                    found.append(int(child))
        return found

    deadline = time.monotonic() + 300
    while not list(data.glob("*.done")) or len(workers()) < 2:  # a stage finished, the next ones running
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()[-2000:]
        time.sleep(0.1)
    finished = {p: p.read_text() for p in tmp_path.rglob("*.done")}
    os.kill(workers()[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 1 and "Traceback" not in err, err[-3000:]
    assert lines[-1].startswith("error: a worker process died (killed; out of memory?) while running ")
    assert "every finished stage is kept" in lines[-1]
    assert all(p.exists() and p.read_text() == text for p, text in finished.items())  # not one finished lost
    running = lines[-1].split("while running ")[1].split(";")[0].split(", ")
    assert running and not any(Path(r + ".done").exists() for r in running)  # redone by the next run
