"""The stage scripts run in-process, as algorithm1.py, reproduce.py and the studies in tools/ chain
them: step() runs one (script.main(argv)) unless it finished before; run_chains() runs independent
chains of stages in worker processes; SEED_STRIDE is how far a run's --seed moves the scenes it drives."""

import importlib
import os
import shlex
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

SEED_STRIDE = 1_000  # --seed k moves every collection's scenes, and the test sidewalks, by k x this


def step(name: str, main, argv: list[str], output: Path, fresh: bool) -> None:
    """Run one stage (script.main(argv)) unless it finished before. A stage that was interrupted
    (a partial dataset loads fine, so its existence proves nothing) is redone from scratch: so train.py
    and evaluate.py stages are given --overwrite, since the files a redo replaces are its own."""
    print(f"\n$ python {name}.py {shlex.join(argv)}", flush=True)
    done = output.with_name(output.name + ".done")  # written only once the stage has finished
    if done.exists() and output.exists() and not fresh:
        print(f"  (skipped: {output} exists)")
        return
    if output.exists():
        shutil.rmtree(output) if output.is_dir() else output.unlink()
    done.unlink(missing_ok=True)
    start = time.monotonic()
    status = main(argv)
    if status:
        raise SystemExit(f"{name}.py failed with exit status {status}")
    done.write_text(shlex.join([name, *argv]) + "\n")
    print(f"  ({time.monotonic() - start:.0f} s)")


def run_chain(chain: list[tuple], fresh: bool) -> None:
    """Stages (name, argv, output) one after another, in this process; name is the script's
    (collect, train, evaluate: its main(argv) runs)."""
    for name, argv, output in chain:
        step(name, importlib.import_module(name).main, argv, output, fresh)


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
