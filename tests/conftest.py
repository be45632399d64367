import os
from pathlib import Path

import pytest

os.environ["HF_HUB_OFFLINE"] = "1"  # tests never download anything
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """0.6 km of random-policy driving on training scenes: a real LeRobot dataset on disk."""
    import collect

    root = tmp_path_factory.mktemp("data") / "random"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.6", "--out", str(root), "--seed", "21"]) == 0
    return root


@pytest.fixture(scope="session")
def small_checkpoint(small_dataset, tmp_path_factory):
    """A LaND model trained briefly (real train.py) on the small dataset."""
    import train

    out = tmp_path_factory.mktemp("runs") / "land"
    assert train.main(["--data", str(small_dataset), "--steps", "400", "--batch-size", "32", "--eval-every", "400",
                       "--holdout", "0.25", "--out", str(out)]) == 0
    return out / "model.safetensors"


def interruptible():
    """preexec_fn for a child that a test stops with SIGINT: a shell that started the tests in the
    background (`make test &`) left SIGINT ignored, and a child would inherit that."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)

