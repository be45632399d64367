"""The stage scripts run in-process, as algorithm1.py, reproduce.py and the studies in tools/ chain
them: step() runs one, given its config (collect.CollectConfig, train.TrainConfig ...: script.run(config)),
unless it finished before; run_chains() runs independent chains of stages in worker processes;
SEED_STRIDE is how far a run's --seed moves the scenes it drives."""

import importlib
import os
import shlex
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from . import config

SEED_STRIDE = 1_000  # --seed k moves every collection's scenes, and the test sidewalks, by k x this


def step(stage, output: Path, fresh: bool) -> None:
    """Run one stage, given its config, unless it finished before: the script that defines the config's
    class runs it (script.run(config)), after the equivalent command line is printed. A stage that was
    interrupted (a partial dataset loads fine, so its existence proves nothing) is redone from scratch: so
    train.py and evaluate.py stages are given overwrite=True, since the files a redo replaces are their own."""
    script = importlib.import_module(type(stage).__module__)
    command = [f"{script.__name__}.py", *config.argv(stage)]
    print(f"\n$ python {shlex.join(command)}", flush=True)
    done = output.with_name(output.name + ".done")  # written only once the stage has finished
    if done.exists() and output.exists() and not fresh:
        print(f"  (skipped: {output} exists)")
        return
    try:
        config.check(stage)
    except ValueError as e:  # refused before anything of the stage's output is touched
        raise SystemExit(f"{command[0]}: error: {e}") from None
    if output.exists():
        shutil.rmtree(output) if output.is_dir() else output.unlink()
    done.unlink(missing_ok=True)
    start = time.monotonic()
    status = script.run(stage)
    if status:
        raise SystemExit(f"{command[0]} failed with exit status {status}")
    done.write_text(shlex.join(command) + "\n")
    print(f"  ({time.monotonic() - start:.0f} s)")


def run_chain(chain: list[tuple], fresh: bool) -> None:
    """Stages (config, output) one after another, in this process."""
    for stage, output in chain:
        step(stage, output, fresh)


def use_share_of_cores(jobs: int) -> None:
    import torch

    torch.set_num_threads(max(1, (os.cpu_count() or 1) // jobs))


def run_chains(chains: list[list[tuple]], fresh: bool, jobs: int) -> None:
    """Independent chains of stages: in order in this process (jobs 1), or in `jobs` worker processes,
    each with cores / jobs of torch's threads."""
    if jobs == 1 or len(chains) == 1:
        for chain in chains:
            run_chain(chain, fresh)
        return
    with ProcessPoolExecutor(min(jobs, len(chains)), mp_context=get_context("spawn"),
                             initializer=use_share_of_cores, initargs=(jobs,)) as pool:
        futures = [pool.submit(run_chain, chain, fresh) for chain in chains]
        try:
            for f in futures:
                f.result()  # a failed stage's SystemExit comes back here
        except BaseException:
            pool.shutdown(cancel_futures=True)  # the chains running finish; none starts
            raise
