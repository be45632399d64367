"""Training throughput of train.py's LaND step with the CPU encoder, and its data pipeline alone.

Targets checked (printed, never asserted):
  (a) at least 1,000 training samples per second (forward, eq. 1 + L2, backward, Adam);
  (b) the data pipeline (balanced window sampling, padding, image gather, tensors) at least 5x
      faster than the model step, so it is never the bottleneck.

It records a small real dataset with collect.py (or takes --data), loads it as train.py does and
times both parts separately over the same batches.

    python benchmarks/train_speed.py [--batch-size 32] [--data DIR ...]
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import collect  # noqa: E402
import train  # noqa: E402
from benchmarks._machine import describe  # noqa: E402
from land.dataset import load  # noqa: E402
from land.model import DisengagementModel, ModelConfig  # noqa: E402
from land.windows import Windows  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batch-size", type=int, default=32, help="minibatch (paper: 32)")
    p.add_argument("--steps", type=int, default=200, help="timed steps")
    p.add_argument("--data", nargs="+", help="datasets to use (default: record 1 km of random driving)")
    args = p.parse_args()
    print(describe("torch", "numpy"), f"; torch threads {torch.get_num_threads()}")
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if not data:
            data = [str(Path(tmp) / "random")]
            collect.main(["--sim", "--policy", "random", "--km", "1", "--out", data[0]])
        frames = load(data)
    rng = np.random.default_rng(0)
    windows = Windows.of(frames, 4)
    pad = frames.turn
    model = DisengagementModel(ModelConfig())
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)

    def batch():
        idx, acts, labels = windows.build(frames, windows.balanced(args.batch_size, rng), rng, pad)
        return train.batch_tensors(frames, idx, acts, labels, "cpu")

    def update(images, acts, labels):
        logits = model(images, acts)
        ce = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none").sum(1).mean()
        loss = ce + train.l2_penalty(model, 1e-2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for _ in range(10):
        update(*batch())
    data_s, model_s = [], []
    for _ in range(args.steps):
        t = time.perf_counter()
        b = batch()
        t2 = time.perf_counter()
        update(*b)
        data_s.append(t2 - t)
        model_s.append(time.perf_counter() - t2)
    data_rate = args.batch_size / statistics.median(data_s)
    model_rate = args.batch_size / statistics.median(model_s)
    step_s = statistics.median(data_s) + statistics.median(model_s)
    total = args.batch_size / step_s
    print(f"{len(frames)} frames in memory, batch {args.batch_size}, small_cnn")
    print(f"training: {total:.0f} samples/s (median step {1e3 * step_s:.1f} ms)"
          f" -- target >= 1000: {'MET' if total >= 1000 else 'NOT MET'}")
    print(f"data pipeline alone: {data_rate:.0f} samples/s; model step alone: {model_rate:.0f} samples/s; "
          f"ratio {data_rate / model_rate:.0f}x -- target >= 5x: {'MET' if data_rate >= 5 * model_rate else 'NOT MET'}")


if __name__ == "__main__":
    main()
