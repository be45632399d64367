"""The stage scripts run in-process, as algorithm1.py, reproduce.py and the studies in tools/ chain
them: step() runs one, given its config (collect.CollectConfig, train.TrainConfig ...: script.run(config)),
unless it finished before; run_graph() runs stages in worker processes, each once the stages it needs
have finished (run_chains(): independent chains of them); SEED_STRIDE is how far a run's --seed moves
the scenes it drives."""

import importlib
import os
import shlex
import shutil
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

from . import config

SEED_STRIDE = 1_000  # --seed k moves every collection's scenes, and the test sidewalks, by k x this


def step(stage, output: Path, fresh: bool) -> float:
    """Run one stage, given its config, unless it finished before: the script that defines the config's
    class runs it (script.run(config)), after the equivalent command line is printed. A stage that was
    interrupted (a partial dataset loads fine, so its existence proves nothing) is redone from scratch: so
    train.py and evaluate.py stages are given overwrite=True, since the files a redo replaces are their own.
    Returns the seconds it ran (0 where skipped)."""
    script = importlib.import_module(type(stage).__module__)
    command = [f"{script.__name__}.py", *config.argv(stage)]
    print(f"\n$ python {shlex.join(command)}", flush=True)
    done = output.with_name(output.name + ".done")  # written only once the stage has finished
    if done.exists() and output.exists() and not fresh:
        print(f"  (skipped: {output} exists)")
        return 0.0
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
    seconds = time.monotonic() - start
    print(f"  ({seconds:.0f} s)")
    return seconds


@dataclass
class Task:
    """A stage (a script's config), the output it writes, and the outputs of the tasks it needs first."""
    stage: object
    output: Path
    needs: tuple = ()


def use_share_of_cores(jobs: int) -> None:
    import torch

    torch.set_num_threads(max(1, (os.cpu_count() or 1) // jobs))


def run_graph(tasks: list[Task], fresh: bool, jobs: int) -> dict[Path, float]:
    """Run every task once the tasks it needs (those in the list) have finished: in this process (jobs 1),
    or in `jobs` worker processes with cores / jobs of torch's threads each. A free worker takes the first
    ready task in the list, so list the long ones first: no worker idles while a task could run, as it
    did when the stages went in phases, each waiting for the last of the one before. Every stage runs
    with the same threads in any order, so the order changes no result. Returns each output's seconds."""
    outputs = {t.output for t in tasks}
    pending, running, seconds = list(tasks), {}, {}

    def ready(t: Task) -> bool:
        return all(n in seconds or n not in outputs for n in t.needs)

    def next_ready() -> Task | None:
        t = next((t for t in pending if ready(t)), None)
        if t is not None:
            pending.remove(t)
        return t

    if jobs == 1:
        while (t := next_ready()) is not None:
            seconds[t.output] = step(t.stage, t.output, fresh)
    else:
        # A killed worker's semaphores are the resource tracker's to clean up; its warning about them at
        # exit would come after our one line. The tracker takes its warning filters from these when it starts.
        if (quiet := "ignore:resource_tracker:UserWarning") not in sys.warnoptions:
            sys.warnoptions.append(quiet)
        with ProcessPoolExecutor(min(jobs, len(tasks)), mp_context=get_context("spawn"),
                                 initializer=use_share_of_cores, initargs=(jobs,)) as pool:
            try:
                while pending or running:
                    while len(running) < jobs and (t := next_ready()) is not None:
                        running[pool.submit(step, t.stage, t.output, fresh)] = t
                    if not running:
                        break  # what is pending waits on itself
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in done:
                        task = running.pop(future)
                        try:
                            seconds[task.output] = future.result()  # a failed stage's SystemExit
                        except BrokenProcessPool:  # a worker was killed (the OOM killer, kill -9): all stop
                            lost = ", ".join(str(t.output) for t in [task, *running.values()])
                            raise SystemExit(f"error: a worker process died (killed; out of memory?) while "
                                             f"running {lost}; every finished stage is kept, and the same "
                                             "command goes on from them") from None
            except BaseException:
                pool.shutdown(cancel_futures=True)  # the stages running finish; none starts
                raise
    if pending:
        raise ValueError(f"tasks that need each other: {', '.join(str(t.output) for t in pending)}")
    return seconds


def run_chains(chains: list[list[tuple]], fresh: bool, jobs: int) -> dict[Path, float]:
    """Independent chains of stages (config, output), each stage after the one before it; one chain runs
    in this process, with all of torch's threads."""
    return run_graph([Task(stage, output, (chain[i - 1][1],) if i else ())
                      for chain in chains for i, (stage, output) in enumerate(chain)], fresh,
                     jobs if len(chains) > 1 else 1)
