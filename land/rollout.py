"""The planner's rollout, fast: model.rollout for one image and N action sequences without autograd,
in cache-sized chunks into buffers allocated once (FastRollout), its stages in the fused C kernels of
land/kernels.py where they measure faster on this machine (choose(), measured once per CPU, build and
size and kept beside the build, so later runs only read it).
"""

import os
import statistics
import sys
import time

import torch

from . import kernels
from .model import ACTION_FEATURES, DisengagementModel, action_inputs, path_features
from .spec import TURN_LIMIT

# What the kernels may take: the action embedding; each step's cell and head; or the whole rollout,
# gate matmuls included, in one call (which then stands for all three), its gates four at a time or
# two at a time for twice the rows (rollout_kernels.c: by_halves; the same bits, a different speed).
STAGES = ("embed", "step", "rollout", "rollout_by_halves")
NAMES = {(): "PyTorch ops", ("embed",): "fused embedding", ("step",): "fused cell+head",
         ("embed", "step"): "fused embedding+cell+head", ("rollout",): "fused rollout",
         ("rollout_by_halves",): "fused rollout, gates by halves"}
MAX_HIDDEN = 128  # the widest LSTM the fused rollout takes (its per-thread buffers live on the stack)


class FastRollout:
    """model.rollout for one image and many action sequences, without autograd, in cache-sized chunks.

    Every LSTM step is one matmul, [x_k | h_(k-1) | 1] @ [W_ih; W_hh; b]. All intermediate tensors
    live in buffers allocated once per chunk size and are written with out=: a fresh multi-megabyte
    tensor costs more in page faults than the arithmetic that fills it. A step's h goes straight into
    the next step's input row, and the output head reads every step's h from there. The action
    embedding, and each step's cell update and output head, can run in fused C kernels (land/kernels.py),
    one pass over memory each where PyTorch ops make four to six: `fused` names the stages that do
    (True: all, False or (): none); where the kernels cannot be built, all run in PyTorch ops. The
    "rollout" stage is all of it, the gate matmuls too, in one call to the kernels (lstm_rollout), which
    splits the rows into its own cache-sized blocks (the chunk is then unused); "rollout_by_halves" is
    the same with the gates summed two at a time ("rollout" wins where both are named).
    """

    def __init__(self, model: DisengagementModel, fused=True):
        fused = STAGES if fused is True else tuple(fused or ())
        self.kernels = kernels.load() if fused else None  # None: the same arithmetic in PyTorch ops
        lstm, embed, head = model.lstm, model.action_embedding, model.output_head
        hidden = lstm.hidden_size
        # Gates reordered (i, f, o | g) so one sigmoid covers three of them.
        order = torch.cat([torch.arange(0, 2 * hidden), torch.arange(3 * hidden, 4 * hidden),
                           torch.arange(2 * hidden, 3 * hidden)])
        w_ih = lstm.weight_ih_l0.detach()[order].t()
        w_hh = lstm.weight_hh_l0.detach()[order].t()
        bias = (lstm.bias_ih_l0 + lstm.bias_hh_l0).detach()[order]
        self.lstm_weight = torch.cat([w_ih, w_hh, bias[None]]).contiguous()  # (E + hidden + 1, 4 hidden)
        # The action embedding Dense(F -> E) ReLU Dense(E -> E) ReLU, and the head Dense(hidden -> 32) ReLU
        # Dense(32 -> 1), as (weight^T, bias) pairs; with the paper's input (F = 1, the scaled turn) the first
        # layer is a broadcast product, which the stage kernel takes; with path features (F = 4) the
        # stage path embeds in PyTorch, the whole-rollout kernel takes either.
        self.features = model.config.action_features
        w1 = embed[0].weight.detach()
        self.embed1 = (w1[:, 0].clone() if ACTION_FEATURES[self.features] == 1 else w1.t().contiguous(),
                       embed[0].bias.detach().clone())
        self.embed2 = (embed[2].weight.detach().t().contiguous(), embed[2].bias.detach().clone())
        self.head1 = (head[0].weight.detach().t().contiguous(), head[0].bias.detach().clone())
        self.head2 = (head[2].weight.detach().t().contiguous(), head[2].bias.detach().clone())
        self.embedding, self.hidden = w_ih.shape[0], hidden
        self.workspaces = {}
        # Which stages the kernels take (their accumulators are at most MAX_WIDTH wide), and the weights'
        # addresses for them, fixed for the life of these tensors.
        narrow = self.embedding <= kernels.MAX_WIDTH and len(self.head1[1]) <= kernels.MAX_WIDTH
        scalar = self.features == "turn"  # the stage kernel embeds a scalar action
        whole = {"rollout", "rollout_by_halves"} & set(fused)
        self.whole = self.kernels is not None and bool(whole) and narrow and hidden <= MAX_HIDDEN
        self.by_halves = self.whole and whole == {"rollout_by_halves"}
        self.fused_embed = (self.kernels is not None and "embed" in fused and self.embedding <= kernels.MAX_WIDTH
                            and not self.whole and scalar)
        self.fused_cell = self.kernels is not None and "step" in fused and not self.whole
        self.fused_head = self.fused_cell and len(self.head1[1]) <= kernels.MAX_WIDTH
        self.fused = (("rollout_by_halves",) if self.by_halves else ("rollout",)) if self.whole else tuple(
            s for s, on in zip(STAGES, (self.fused_embed, self.fused_cell)) if on)
        self.embed_ptrs = tuple(t.data_ptr() for t in self.embed1 + self.embed2)
        self.head_ptrs = tuple(t.data_ptr() for t in self.head1 + self.head2)
        if self.whole:
            self.pack(w_ih, w_hh, bias)

    def pack(self, w_ih: torch.Tensor, w_hh: torch.Tensor, bias: torch.Tensor) -> None:
        """The gate weights in lstm_rollout's panels: panel u holds the rows [W_ih; W_hh] and the gate
        columns (i, f, o, g) of `lanes` hidden units, the hidden size padded with zero weights to a
        multiple of lanes (the kernels' vector width)."""
        e, hd, lanes = self.embedding, self.hidden, self.kernels.rollout_lanes()
        hp = -(-hd // lanes) * lanes
        full = torch.zeros(e + hp, 4, hp)  # (row, gate, unit)
        full[:e, :, :hd] = w_ih.reshape(e, 4, hd)
        full[e: e + hd, :, :hd] = w_hh.reshape(hd, 4, hd)
        b = torch.zeros(4, hp)
        b[:, :hd] = bias.view(4, hd)
        by_panel = full.view(e + hp, 4, hp // lanes, lanes).permute(2, 0, 1, 3)  # (panel, row, gate, lane)
        self.panels = by_panel.contiguous()
        self.bias = b.view(4, hp // lanes, lanes).transpose(0, 1).contiguous().view(-1)
        self.w_hh = by_panel[:, e: e + hd].permute(1, 0, 2, 3).reshape(hd, -1).contiguous()  # for bias0
        self.bias0, self.c0 = torch.empty_like(self.bias), torch.zeros(hp)
        self.padded = hp
        self.rollout_ptrs = (self.panels.data_ptr(), self.bias.data_ptr(), self.bias0.data_ptr(),
                             *self.embed_ptrs, *self.head_ptrs)

    def whole_rollout(self, h0: torch.Tensor, c0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The rollout in one call to the kernels: every row starts from the same (h0, c0), so the first
        step's recurrent product h0 W_hh is one vector, added to the bias (bias0)."""
        n, horizon = actions.shape
        torch.addmm(self.bias, h0, self.w_hh, out=self.bias0[None])
        self.c0[: self.hidden] = c0[0]
        logits = torch.empty(horizon, n)
        inputs = action_inputs(actions, self.features).contiguous()  # (N, H, F)
        f = inputs.shape[-1]
        self.kernels.lstm_rollout(self.by_halves, inputs.data_ptr(), horizon * f, f, f, logits.data_ptr(), 1, n, n,
                                  horizon, self.embedding, self.padded, self.hidden, len(self.head1[1]),
                                  self.c0.data_ptr(), *self.rollout_ptrs)
        return logits.t()

    def workspace(self, rows: int, horizon: int) -> dict:
        key = (rows, horizon)
        if key not in self.workspaces:
            e, hd, mid = self.embedding, self.hidden, self.head1[0].shape[1]
            inputs = torch.empty(horizon + 1, rows, e + hd + 1)  # row k: [x_k | h_(k-1) | 1]
            inputs[..., -1] = 1.0
            self.workspaces[key] = dict(
                inputs=inputs, gates=torch.empty(rows, 4 * hd), c=torch.empty(rows, hd),
                tanh_c=torch.empty(rows, hd), embed1=torch.empty(horizon, rows, e),
                embed2=torch.empty(horizon * rows, e), head1=torch.empty(horizon * rows, mid),
                logits=torch.empty(horizon * rows, 1))
        return self.workspaces[key]

    def embed(self, scaled: torch.Tensor, w: dict) -> None:
        """Scaled actions (H, rows), or path features (H, rows, 4) -> the action embedding, into x_k of
        every inputs row."""
        e, inputs = self.embedding, w["inputs"]
        if self.fused_embed:
            horizon, rows = scaled.shape
            self.kernels.embed_actions(scaled.data_ptr(), scaled.stride(0), inputs.data_ptr(), horizon, rows,
                                       inputs.shape[-1], e, *self.embed_ptrs)
            return
        if scaled.dim() == 3:
            torch.addmm(self.embed1[1], scaled.reshape(-1, scaled.shape[-1]), self.embed1[0],
                        out=w["embed1"].view(-1, e)).relu_()
            scaled = scaled[..., 0]  # (only its shape is read below)
        else:
            torch.addcmul(self.embed1[1], scaled[..., None], self.embed1[0], out=w["embed1"]).relu_()
        torch.addmm(self.embed2[1], w["embed1"].view(-1, e), self.embed2[0], out=w["embed2"])
        torch.clamp_min(w["embed2"].view(*scaled.shape, e), 0.0, out=inputs[: len(scaled), :, :e])

    def cell(self, gates: torch.Tensor, c_prev: torch.Tensor, c: torch.Tensor, h_out: torch.Tensor,
             logits: torch.Tensor | None, w: dict) -> None:
        """c = sigmoid(f) c_prev + sigmoid(i) tanh(g); h = sigmoid(o) tanh(c), h written into h_out;
        c_prev is c, or at the first step the initial state broadcast over the rows (stride 0). With
        logits (fused kernels only), the output head on h as well, into logits (rows,)."""
        hd = self.hidden
        if self.fused_cell:
            self.kernels.lstm_step(gates.data_ptr(), c_prev.data_ptr(), c_prev.stride(0), c.data_ptr(),
                                   h_out.data_ptr(), h_out.stride(0), len(c), hd,
                                   None if logits is None else logits.data_ptr(), len(self.head1[1]),
                                   *self.head_ptrs)
            return
        if c_prev is not c:
            c.copy_(c_prev)
        gates[:, : 3 * hd].sigmoid_()
        gates[:, 3 * hd:].tanh_()
        c.mul_(gates[:, hd: 2 * hd]).addcmul_(gates[:, :hd], gates[:, 3 * hd:])
        torch.tanh(c, out=w["tanh_c"])
        torch.mul(w["tanh_c"], gates[:, 2 * hd: 3 * hd], out=h_out)

    def head(self, h: torch.Tensor, logits: torch.Tensor, w: dict) -> None:
        """Every step's h (H, rows, hidden), a strided view of the inputs -> logits (H, rows), in PyTorch
        ops (the fused kernels do this inside cell)."""
        horizon, rows, hd = h.shape
        torch.addmm(self.head1[1], h.reshape(horizon * rows, hd), self.head1[0], out=w["head1"]).relu_()
        torch.addmm(self.head2[1], w["head1"], self.head2[0], out=w["logits"])
        logits.copy_(w["logits"].view(horizon, rows))

    @torch.inference_mode()
    def __call__(self, h0: torch.Tensor, c0: torch.Tensor, actions: torch.Tensor, chunk: int) -> torch.Tensor:
        """(h0, c0) of shape (1, hidden), actions (N, H) -> logits (N, H)."""
        if self.whole:
            return self.whole_rollout(h0, c0, actions.float().contiguous())
        e, hd = self.embedding, self.hidden
        n, horizon = actions.shape
        if self.features == "path":
            scaled = path_features(actions).transpose(0, 1).contiguous()  # (H, N, 4), step-major
        else:
            scaled = (actions / TURN_LIMIT).t().contiguous()  # (H, N), step-major; a / 0.5 as the original
        logits = torch.empty(horizon, n)
        has_h0 = set()  # workspaces whose first input rows hold h0 (no step writes them)
        for s in range(0, n, chunk):
            rows = min(chunk, n - s)
            w = self.workspace(rows, horizon)
            inputs, gates, c = w["inputs"], w["gates"], w["c"]
            self.embed(scaled[:, s: s + rows], w)
            if rows not in has_h0:
                inputs[0, :, e: e + hd] = h0
                has_h0.add(rows)
            for k in range(horizon):
                torch.mm(inputs[k], self.lstm_weight, out=gates)
                self.cell(gates, c0.expand(rows, -1) if k == 0 else c, c, inputs[k + 1, :, e: e + hd],
                          logits[k, s: s + rows] if self.fused_head else None, w)
            if not self.fused_head:
                self.head(inputs[1:, :, e: e + hd], logits[:, s: s + rows], w)
        return logits.t()


def _times_ms(rollouts: dict, n: int, horizon: int, chunk: int, budget_s: float = 1.5) -> dict:
    """Times (ms) of each rollout on the same random inputs, interleaved (a load spike on a shared
    machine then hits every candidate alike), 7 to 31 of each in about budget_s."""
    g = torch.Generator().manual_seed(0)  # not the global generator: timing must not change a run
    h0, c0 = torch.randn(2, 1, next(iter(rollouts.values())).hidden, generator=g)
    actions = (torch.rand(n, horizon, generator=g) - 0.5) * TURN_LIMIT * 2
    times = {name: [] for name in rollouts}
    for name, rollout in rollouts.items():  # warm-up: workspaces, page faults, the first call's costs
        rollout(h0, c0, actions, chunk)
        start = time.perf_counter()
        rollout(h0, c0, actions, chunk)
        times[name].append(time.perf_counter() - start)
    repeats = int(min(31, max(7, budget_s / sum(t[0] for t in times.values()))))
    for r in range(repeats):
        for name in list(rollouts)[r % len(rollouts):] + list(rollouts)[: r % len(rollouts)]:  # rotate the order
            start = time.perf_counter()
            rollouts[name](h0, c0, actions, chunk)
            times[name].append(time.perf_counter() - start)
    return {name: [1e3 * x for x in t[1:]] for name, t in times.items()}


def _other_work():
    """A function giving how many cores' worth of other processes ran since this call (where Linux's
    /proc/stat tells; else 0): the machine's busy CPU time, less this process's, over the wall time."""
    def busy():
        try:
            with open("/proc/stat") as f:
                t = [int(x) for x in f.readline().split()[1:9]]  # user nice system idle iowait irq softirq steal
            return (sum(t) - t[3] - t[4]) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    machine, ours, start = busy(), time.process_time(), time.perf_counter()

    def since() -> float:
        now = busy()
        if machine is None or now is None:
            return 0.0
        return max(0.0, now - machine - (time.process_time() - ours)) / (time.perf_counter() - start)
    return since


MAX_SPREAD = 0.25  # the unsteadiness (see choose) above which an unclear verdict is not kept
_UNKEPT = {}  # such verdicts, for the rest of this process only


def choose(model: DisengagementModel, n: int, chunk: int) -> dict:
    """Which stages the fused kernels take on this machine at these sizes: the fastest of the
    candidates (PyTorch ops alone among them, so the choice is never slower than it, as measured), as
    {"fused": [stages], "medians_ms": {candidate: ms}, "measured": bool}. Measured once, with a
    one-line note on stderr, then read from beside the kernel build (land/kernels.py)."""
    lib = kernels.load()
    if lib is None:
        return {"fused": [], "medians_ms": {}, "measured": False}
    rows = min(n, chunk)
    key = {"build": lib.build, "torch": torch.__version__, "threads": torch.get_num_threads(), "samples": n,
           "chunk": rows, "horizon": model.config.horizon, "hidden": model.lstm.hidden_size,
           "embedding": model.action_embedding[0].out_features,
           "features": model.config.action_features, "head": model.output_head[0].out_features}
    record = kernels.read_choice(key) or _UNKEPT.get(str(key))
    if record is not None and set(record["fused"]) <= set(STAGES):
        return {**record, "measured": False}
    candidates = {}
    for stages in NAMES:  # those the kernels cannot take at these widths are left out
        rollout = FastRollout(model, stages)
        candidates.setdefault(rollout.fused, rollout)
    other_work = _other_work()
    times = _times_ms({NAMES[s]: r for s, r in candidates.items()}, n, model.config.horizon, rows)
    others = other_work()
    medians = {name: statistics.median(t) for name, t in times.items()}
    quartiles = {name: statistics.quantiles(t, n=4) for name, t in times.items()}
    best = min(candidates, key=lambda s: medians[NAMES[s]])
    # A verdict is kept for later runs only if no other work took the cores our threads ran on (it
    # slows the PyTorch ops' many thread hand-offs far more than the kernels: 1.2 s against 0.3 s a
    # rollout, steadily, with two threads on two busy cores), and if the times were steady (the worst
    # candidate's interquartile range over its median) or the kernels won clearly (their upper
    # quartile below the PyTorch ops' lower one); else it serves this run only.
    spread = max(q[2] / q[0] - 1 for q in quartiles.values())
    clear = best != () and quartiles[NAMES[best]][2] < quartiles[NAMES[()]][0]
    cores = os.cpu_count() or 1
    record = {"fused": list(best), "medians_ms": medians, "spread": spread, "other_cores": others}
    shown = "; ".join(f"{name} {ms:.2f}" for name, ms in medians.items())
    if others > max(0, cores - torch.get_num_threads()) + 0.25:  # more than the cores our threads leave
        why = f"other work took {others:.1f} of the {cores} cores meanwhile"
    elif spread > MAX_SPREAD and not clear:
        why = f"the timings were unsteady (spread {spread:.0%}: a busy machine?)"
    else:
        why = None
    if why is None:
        kept = f"kept in {kernels.write_choice(key, record)}"
    else:
        _UNKEPT[str(key)] = record
        kept = f"for this run only: {why}"
    print(f"land.rollout: timed the rollout (N = {n}, H = {model.config.horizon}; medians in ms: {shown}): "
          f"using {NAMES[best]}, {kept}", file=sys.stderr)
    return {**record, "measured": True}
