"""The stage scripts run in-process, as algorithm1.py, reproduce.py and the studies in tools/ chain
them: step() runs one (script.main(argv)) unless it finished before; SEED_STRIDE is how far a run's
--seed moves the scenes it drives."""

import shlex
import shutil
import time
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
