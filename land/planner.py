"""Planning and control (paper III-C, eqs. 2-3): the zeroth-order optimiser of Nagabandi et al. 2019
(PDDM), as in the original code (reference.md), with one iteration per control step.

    shift     m_shift[h] = m[min(h + 1, H - 1)]                          (warm start)
    noise     eps ~ N(0, (sigma * (upper - lower) / 2)^2)
    filter    a_0 = beta * (m[0] + eps_0) + (1 - beta) * m[0]
              a_h = beta * (m_shift[h] + eps_h) + (1 - beta) * a_{h-1},   clipped to the limits
    cost      C = sum_h d_hat_{t+h} + alpha * ||a_{t+h} - g||^2              (eq. 2)
    update    p_i = exp(gamma * (-C_i - max(-C))) / Z,   m_new = sum_i p_i a_i
    execute   m_new[0] (MPC), keep m_new as the next warm start

The image is encoded once per step and the LSTM state is broadcast over the N samples; the rollout
runs in chunks that fit the CPU's cache, its action embedding, cell and head in fused C kernels where a
compiler can build them and they are faster on this machine, or all of it, gate matmuls included, in
one kernel call (the same weights and, to float rounding, the same numbers as model.rollout). Which
stages the kernels take is measured once per CPU, build and size (`choose`) and kept beside the
build, so that later runs only read it.
"""

import os
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np
import torch

from . import flags, kernels
from .config import option
from .model import ACTION_FEATURES, DisengagementModel, action_inputs, path_features
from .spec import STEP_M, TURN_LIMIT


@dataclass
class PlannerConfig:
    """the LaND planner (land/planner.py)"""
    num_samples: int = option(8192, "N, sampled action sequences", rule=flags.at_least(1))
    sigma: float = option(1.0, "noise scale, in half action ranges", rule=flags.NON_NEGATIVE)
    beta: float = option(0.5, "noise filter coefficient", rule=flags.between(0, 1))
    gamma: float = option(50.0, "reward-weighting temperature", rule=flags.NON_NEGATIVE)
    alpha: float = option(0.0, "weight of the goal-heading term of eq. 2 (0: no junctions to choose at)",
                          rule=flags.NON_NEGATIVE)
    goal: float = option(0.0, "goal heading change g (rad)", rule=flags.FINITE)
    code_cost: bool = option(False, "the original code's cost: 0.5^h weights (sum H), + 0.05 a^2, mean over the "
                                    "horizon")
    disagreement: float = 0.0  # weight of an ensemble's spread in the cost (land/ensemble.py; 0: the paper's)
    chunk: int = 2048  # samples per rollout chunk (cache-sized)
    fused: bool = option(True, "run the rollout in PyTorch ops only, not the fused C kernels of land/kernels.py "
                               "(by default they take the stages where they measure faster here)",
                         flag="--no-fused-kernels")
    seed: int = 0  # the sampling noise's; each script gives its own --seed


# What the kernels may take: the action embedding; each step's cell and head; or the whole rollout,
# gate matmuls included, in one call (which then stands for all three).
STAGES = ("embed", "step", "rollout")
NAMES = {(): "PyTorch ops", ("embed",): "fused embedding", ("step",): "fused cell+head",
         ("embed", "step"): "fused embedding+cell+head", ("rollout",): "fused rollout"}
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
    splits the rows into its own cache-sized blocks (the chunk is then unused).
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
        self.whole = self.kernels is not None and "rollout" in fused and narrow and hidden <= MAX_HIDDEN
        self.fused_embed = (self.kernels is not None and "embed" in fused and self.embedding <= kernels.MAX_WIDTH
                            and not self.whole and scalar)
        self.fused_cell = self.kernels is not None and "step" in fused and not self.whole
        self.fused_head = self.fused_cell and len(self.head1[1]) <= kernels.MAX_WIDTH
        self.fused = ("rollout",) if self.whole else tuple(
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
        self.kernels.lstm_rollout(inputs.data_ptr(), horizon * f, f, f, logits.data_ptr(), 1, n, n, horizon,
                                  self.embedding, self.padded, self.hidden, len(self.head1[1]),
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
    print(f"land.planner: timed the rollout (N = {n}, H = {model.config.horizon}; medians in ms: {shown}): "
          f"using {NAMES[best]}, {kept}", file=sys.stderr)
    return {**record, "measured": True}


class Planner:
    """The LaND policy: plan(image) -> heading change for the next 0.5 m."""

    def __init__(self, model: DisengagementModel, config: PlannerConfig = PlannerConfig()):
        self.model, self.config = model.eval(), config
        self.horizon = model.config.horizon
        # The kernels' stages where they measured faster here (`choose`); --no-fused-kernels: none.
        self.choice = choose(model, config.num_samples, config.chunk) if config.fused else None
        self.rollout = FastRollout(model, self.choice["fused"] if config.fused else ())
        self.generator = torch.Generator().manual_seed(config.seed)
        h = np.arange(self.horizon)
        weights = 0.5**h * self.horizon / (0.5**h).sum() if config.code_cost else np.ones(self.horizon)
        self.weights = torch.tensor(weights, dtype=torch.float32)
        self.reset()

    def reset(self) -> None:
        """A fresh stretch: forget the warm start."""
        self.mean = torch.zeros(self.horizon)
        self.last = None  # (actions, probabilities, best index) of the last step, for the viewers

    def noise(self) -> torch.Tensor:
        """eps ~ N(0, (sigma * (upper - lower) / 2)^2), shape (N, H)."""
        std = self.config.sigma * TURN_LIMIT  # (upper - lower) / 2 = TURN_LIMIT
        return torch.randn(self.config.num_samples, self.horizon, generator=self.generator) * std

    def sample(self, mean: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Filtered action sequences around the warm-started mean (N, H), as the original code."""
        beta = self.config.beta
        shifted = torch.cat([mean[1:], mean[-1:]])
        actions = torch.empty_like(eps)
        actions[:, 0] = beta * (mean[0] + eps[:, 0]) + (1 - beta) * mean[0]
        for h in range(1, eps.shape[1]):
            actions[:, h] = beta * (shifted[h] + eps[:, h]) + (1 - beta) * actions[:, h - 1]
        return actions.clamp_(-TURN_LIMIT, TURN_LIMIT)

    def cost(self, prob: torch.Tensor, actions: torch.Tensor, spread: torch.Tensor | None = None) -> torch.Tensor:
        cfg = self.config
        per_step = self.weights * prob + cfg.alpha * (actions - cfg.goal) ** 2  # eq. 2
        if spread is not None and cfg.disagreement:  # an ensemble's std of d_hat per step: avoid what it doubts
            per_step = per_step + cfg.disagreement * spread
        if cfg.code_cost:
            return (per_step + 0.05 * actions**2).mean(1)
        return per_step.sum(1)

    def update(self, actions: torch.Tensor, cost: torch.Tensor) -> torch.Tensor:
        """The reward-weighted mean of the samples (softmax of -gamma * cost)."""
        score = -cost
        p = torch.exp(self.config.gamma * (score - score.max()))
        p /= p.sum()
        return (p[:, None] * actions).sum(0)

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        image = torch.from_numpy(np.ascontiguousarray(obs.image))[None]
        h0, c0 = self.model.initial_state(image)  # the image is encoded once per step
        actions = self.sample(self.mean, self.noise())
        prob = torch.sigmoid(self.rollout(h0, c0, actions, self.config.chunk))
        cost = self.cost(prob, actions)
        self.mean = self.update(actions, cost)
        self.last = (h0, c0, actions, prob)
        return float(self.mean[0])

    @torch.inference_mode()
    def candidate_paths(self, count: int = 64) -> tuple[np.ndarray, np.ndarray] | None:
        """Fig. 8: a subsample of the last step's candidates as robot-frame paths (K, H+1, 2) with
        their mean predicted probability of disengagement; row 0 is the executed plan (the new mean).
        Watching must not change the drive: the subsample is every k-th candidate (they are i.i.d., so
        that is as fair as a random pick), and nothing here draws from the planner's generator."""
        if self.last is None:
            return None
        h0, c0, actions, prob = self.last
        pick = torch.linspace(0, len(actions) - 1, min(count - 1, len(actions))).long()
        executed = torch.sigmoid(self.rollout(h0, c0, self.mean[None], 1)).mean(1)
        seqs = torch.cat([self.mean[None], actions[pick]]).numpy()
        probs = torch.cat([executed, prob[pick].mean(1)]).numpy()
        return paths_of(seqs), probs


def paths_of(actions: np.ndarray) -> np.ndarray:
    """Heading-change sequences (K, H) -> robot-frame positions (K, H+1, 2) with the original path
    model: yaw += turn; pos += 0.5 * (cos yaw, sin yaw)."""
    yaw = np.cumsum(actions, axis=1)
    steps = STEP_M * np.stack([np.cos(yaw), np.sin(yaw)], -1)
    return np.concatenate([np.zeros((len(actions), 1, 2)), np.cumsum(steps, axis=1)], 1)
