"""Study 3 of docs/beyond_the_paper.md: goals at junctions, eq. 2's alpha * ||a - g||^2 term.

LaND drives junction scenes (sim2d/junctions.py: the test palette's scenes from --first-scene with
side paths, and a route of left/straight commands) with the exact monitor. While the route's cue is
on (CUE_M before a junction until the robot has taken an arm) the planner's goal term is on, g =
--goal-left for a left command and 0 for straight; elsewhere alpha = 0, the paper's planner. Measured
per alpha: the share of junctions where the robot took the commanded arm (a disengagement between
the cue and the decision fails the junction), and metres per disengagement over the whole drive.
The models are study 1's exact-monitor models (one per seed), each on its own scenes.

    python tools/junction_study.py --seeds 0 1 2
    python tools/junction_study.py --plot

With --probe, also a drive at alpha = 0 per seed that, at every step of a left cue, scores turns held
for the horizon: the model's P(disengaged within H) against the simulator's truth (why the robot does
or does not turn in).

Writes results/beyond/junctions/ (sK_alphaA.json, probe_sK.json, summary.json, table.md) and
docs/img/junctions.png.
"""

import json
import statistics
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from land import config, flags, stages
from land.config import nested, option
from land.drive import run
from land.model import load
from land.planner import Planner, PlannerConfig
from land.sim import SimRobot
from sim2d.junctions import JunctionEnv

ALPHAS = (0.0, 0.3, 1.0, 3.0, 10.0)
PROBE_TURNS = (0.0, 0.2, 0.4, 0.5)  # rad per 0.5 m step, held for the horizon (--probe)


class GoalCue:
    """The LaND planner with eq. 2's goal term on while the route's cue is: g from the command."""

    def __init__(self, planner: Planner, env: JunctionEnv, alpha: float, goals: dict):
        self.planner, self.env, self.alpha, self.goals = planner, env, alpha, goals
        self.reset = planner.reset

    def __call__(self, obs) -> float:
        cue = self.env.route_cue()
        self.planner.config = replace(self.planner.config, alpha=self.alpha if cue else 0.0,
                                      goal=self.goals.get(cue, 0.0))
        return self.planner(obs)


class LeftProbe:
    """Wraps a policy; at every step where the route says "left", scores PROBE_TURNS held for the
    horizon: the model's P(disengaged within H) and the simulator's truth (SidewalkEnv.outcomes)."""

    def __init__(self, policy, model, env: JunctionEnv):
        self.policy, self.model, self.env, self.reset = policy, model, env, policy.reset
        self.rows = []  # per cue step: (P per sequence, truth per sequence)

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        if self.env.route_cue() == "left":
            h = self.model.config.horizon
            actions = torch.tensor(PROBE_TURNS, dtype=torch.float32)[:, None].expand(-1, h).contiguous()
            h0, c0 = self.model.initial_state(torch.from_numpy(np.ascontiguousarray(obs.image))[None])
            prob = torch.sigmoid(self.model.rollout(h0, c0, actions)[:, -1]).tolist()
            self.rows.append((prob, self.env.outcomes(actions.numpy())[:, -1].tolist()))
        return self.policy(obs)


def rounded(values: list) -> list:
    return [v if v is None else round(v, 2) for v in values]


def probe(model, scene: int, km: float, planner: PlannerConfig) -> dict:
    """Alpha = 0 (the robot drives on straight): at each left-cue step, is turning left truly safe
    within H, and what does the model say?"""
    robot = SimRobot(seed=scene)
    robot.env = JunctionEnv()
    policy = LeftProbe(GoalCue(Planner(model, replace(planner, seed=scene)), robot.env, 0.0, {}), model, robot.env)
    log, status = run(robot, policy, km * 1000, None, f"left probe from {scene}")
    if status:
        raise SystemExit(f"the drive stopped (status {status})")
    prob = np.array([p for p, _ in policy.rows], float).reshape(-1, len(PROBE_TURNS))
    safe = ~np.array([t for _, t in policy.rows], bool).reshape(-1, len(PROBE_TURNS))
    mean_of = lambda x: float(x.mean()) if len(x) else None
    return {"scene": scene, "cue_steps": len(prob), "turns": list(PROBE_TURNS),
            "truly_safe": [mean_of(safe[:, k]) for k in range(len(PROBE_TURNS))],
            "p_when_safe": [mean_of(prob[safe[:, k], k]) for k in range(len(PROBE_TURNS))],
            "p_when_failing": [mean_of(prob[~safe[:, k], k]) for k in range(len(PROBE_TURNS))]}


@dataclass
class JunctionStudyConfig:
    seeds: list[int] = option([0, 1, 2], "study 1's exact-monitor seeds")
    alphas: list[float] = option(list(ALPHAS), "weights of the goal term", rule=flags.NON_NEGATIVE)
    goal_left: float = option(0.4, "g for a left command (rad per 0.5 m step)", rule=flags.FINITE)
    km: float = option(1.0, "km of junction scenes per drive", rule=flags.POSITIVE)
    first_scene: int = option(150_000, "first junction scene (test palette; seed K adds K x 1000)",
                              rule=flags.at_least(0))
    threads: int = option(1, "torch threads", rule=flags.at_least(1))
    monitor_root: str = option("beyond/monitor", "study 1's runs/ROOT")
    out: str = option("results/beyond/junctions", "results directory")
    figure: str = option("docs/img/junctions.png", "the figure")
    plot: bool = option(False, "only summarise what exists")
    probe: bool = option(False, "also drive once at alpha 0 and, at every left-cue step, score constant turns: the "
                                "model's P(disengaged within H) against the truth (probe_sK.json)")
    planner: PlannerConfig = nested(PlannerConfig, "the planner (alpha and goal are set per drive)",
                                    default=PlannerConfig(num_samples=1024))


def parse_args(argv=None) -> JunctionStudyConfig:
    return config.parse(JunctionStudyConfig, argv, __doc__)


def drive(model, scene: int, alpha: float, goal_left: float, km: float, planner: PlannerConfig) -> dict:
    """One drive over junction scenes from `scene`: every junction's (command, what it took), and the
    distance per disengagement."""
    robot = SimRobot(seed=scene)
    robot.env = JunctionEnv()
    planner = Planner(model, replace(planner, seed=scene))
    log, status = run(robot, GoalCue(planner, robot.env, alpha, {"left": goal_left, "straight": 0.0}),
                      km * 1000, None, f"junctions from {scene}, alpha={alpha:g}")
    if status:
        raise SystemExit(f"the drive stopped (status {status})")
    outcomes = robot.env.junctions_taken
    trials = [(c, t) for c, t in outcomes if t != "skipped"]
    by = {c: [t == c for cc, t in trials if cc == c] for c in ("left", "straight")}
    return {"alpha": alpha, "scene": scene, "metres": log.metres, "disengagements": log.disengagements,
            "m_per_disengagement": log.metres / max(log.disengagements, 1), "outcomes": outcomes,
            "junctions": len(trials), "success": sum(t == c for c, t in trials) / max(len(trials), 1),
            **{f"success_{c}": sum(v) / max(len(v), 1) for c, v in by.items()},
            **{f"junctions_{c}": len(v) for c, v in by.items()}}


def table(rows: list[dict]) -> str:
    out = ["| alpha | junctions taken as commanded (all / left / straight), mean of seeds | junctions per seed | "
           "disengaged at a junction | m per disengagement, per seed | mean |", "|---:|---|---|---:|---|---:|"]
    for alpha in sorted({r["alpha"] for r in rows}):
        mine = [r for r in rows if r["alpha"] == alpha]
        shares = [statistics.mean(r[k] for r in mine) for k in ("success", "success_left", "success_straight")]
        failed = sum(t == "disengaged" for r in mine for _, t in r["outcomes"])
        metres = [r["m_per_disengagement"] for r in mine]
        out.append(f"| {alpha:g} | {' / '.join(f'{100 * s:.0f}%' for s in shares)} | "
                   f"{', '.join(str(r['junctions']) for r in mine)} | {failed} | "
                   f"{', '.join(f'{m:.1f}' for m in metres)} | {statistics.mean(metres):.1f} |")
    return "\n".join(out) + "\n"


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    alphas = sorted({r["alpha"] for r in rows})
    x = {a: k for k, a in enumerate(alphas)}  # alpha spans 0 to 10: even spacing, labelled
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for key, colour, label in (("success", "C0", "all"), ("success_left", "C2", "left commands"),
                               ("success_straight", "C1", "straight commands")):
        for r in rows:
            left.plot(x[r["alpha"]], 100 * r[key], "o", color=colour, alpha=0.35, ms=4)
        left.plot(range(len(alphas)), [100 * statistics.mean(r[key] for r in rows if r["alpha"] == a) for a in alphas],
                  "-", color=colour, label=label)
    for r in rows:
        right.plot(x[r["alpha"]], r["m_per_disengagement"], "o", color="C0", alpha=0.35, ms=4)
    right.plot(range(len(alphas)), [statistics.mean(r["m_per_disengagement"] for r in rows if r["alpha"] == a)
                                    for a in alphas], "-", color="C0")
    for ax in (left, right):
        ax.set_xticks(range(len(alphas)), [f"{a:g}" for a in alphas])
        ax.set_xlabel("alpha (weight of the goal term of eq. 2)")
    left.set(ylabel="junctions taken as commanded (%)", ylim=(0, 102), title="route")
    left.legend(fontsize=8)
    right.set(ylabel="m per disengagement (exact monitor)", title="safety", ylim=(0, None))
    fig.suptitle("LaND at junctions (dots: seeds)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.plot:
        for seed in args.seeds:
            model = load(Path("runs") / args.monitor_root / f"exact_s{seed}" / "model.safetensors", "land")[0]
            for alpha in args.alphas:
                path = out / f"s{seed}_alpha{alpha:g}.json"
                if not path.exists():
                    scene = args.first_scene + stages.SEED_STRIDE * seed
                    result = drive(model, scene, alpha, args.goal_left, args.km, args.planner)
                    path.write_text(json.dumps({"seed": seed, **result}))
            if args.probe and not (out / f"probe_s{seed}.json").exists():
                scene = args.first_scene + stages.SEED_STRIDE * seed
                (out / f"probe_s{seed}.json").write_text(json.dumps({"seed": seed, **probe(model, scene, args.km,
                                                                                            args.planner)}))
    for p in sorted(out.glob("probe_s*.json")):
        r = json.loads(p.read_text())
        print(f"seed {r['seed']}, {r['cue_steps']} left-cue steps; turn held for H: share truly safe, the model's "
              "mean P when safe / when failing: " + "; ".join(
                  f"{t:g}: {s}, {ps} / {pf}"
                  for t, s, ps, pf in zip(r["turns"], *(rounded(r[k]) for k in ("truly_safe", "p_when_safe",
                                                                                  "p_when_failing")))))
    rows = [json.loads(p.read_text()) for p in sorted(out.glob("s*_alpha*.json"))]
    if not rows:
        print("error: no finished drive to summarise", file=sys.stderr)
        return 1
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    (out / "table.md").write_text(table(rows))
    plot(rows, Path(args.figure))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
