"""The configs and the command lines derived from them (land/config.py): every stage's options come
from its dataclass, with defaults in --help; a config's printed command line gives it back; the
commands users already type still parse to what they meant."""

import subprocess
import sys
from dataclasses import dataclass, fields

import pytest

import algorithm1
import collect
import evaluate
import plan
import reproduce
import train
from land import config, flags
from land.config import nested, option
from land.planner import PlannerConfig
from sim2d.monitor import MonitorConfig

from .conftest import ROOT

STAGES = [collect.CollectConfig, train.TrainConfig, plan.PlanConfig, evaluate.EvaluateConfig,
          algorithm1.Algorithm1Config, reproduce.ReproduceConfig]


@dataclass
class Inner:
    """the inner group"""
    width: float = option(1.5, "a width", rule=flags.POSITIVE)
    on: bool = option(True, "turn it off", flag="--no-inner")
    hidden: int = 3  # not an option: no help


@dataclass
class Outer:
    name: str = option("", "a name", required=True)
    files: list[str] = option(["a", "b"], "some files")
    left: bool = option(False, "one side", exclusive="side")
    right: bool = option(False, "the other side", exclusive="side")
    inner: Inner = nested(Inner, prefix="in_")


def test_options_come_from_the_fields_nested_ones_with_their_prefix():
    c = config.parse(Outer, ["--name", "x", "--files", "c", "--in-width", "2", "--no-inner", "--left"])
    assert c == Outer(name="x", files=["c"], left=True, inner=Inner(width=2.0, on=False))
    assert config.parse(Outer, ["--name", "x"]) == Outer(name="x")
    assert Outer().files is not Outer().files  # a list default is copied per instance


@pytest.mark.parametrize("argv, message", [
    ([], "the following arguments are required: --name"),
    (["--name", "x", "--in-width", "0"], "--in-width must be positive and finite, not 0.0"),
    (["--name", "x", "--in-width", "nan"], "--in-width must be positive and finite, not nan"),
    (["--name", "x", "--left", "--right"], "argument --right: not allowed with argument --left"),
    (["--name", "x", "--hidden", "4"], "unrecognized arguments: --hidden 4"),
])
def test_a_bad_command_line_is_one_line_and_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        config.parse(Outer, argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and message in err and err.count("\n") == 1


def test_argv_gives_the_config_back_and_names_only_what_differs():
    c = Outer(name="x", files=["c", "d"], right=True, inner=Inner(width=0.25, on=False, hidden=3))
    assert config.argv(c) == ["--name", "x", "--files", "c", "d", "--right", "--in-width", "0.25", "--no-inner"]
    assert config.parse(Outer, config.argv(c)) == c
    assert config.argv(Outer(name="x")) == ["--name", "x"]


def test_check_refuses_a_config_built_in_code_by_its_options_name():
    with pytest.raises(ValueError, match="--in-width must be positive"):
        config.check(Outer(name="x", inner=Inner(width=-1.0)))
    with pytest.raises(ValueError, match="--method must be one of land, bc, kendall, not ppo"):
        config.check(train.TrainConfig(data=["d"], method="ppo"))
    with pytest.raises(ValueError, match="give one of --sim or --robot"):
        config.check(collect.CollectConfig(out="d"))
    with pytest.raises(ValueError, match="--sim and --robot exclude each other"):
        config.check(collect.CollectConfig(sim=True, robot="/dev/ttyUSB0", out="d"))
    with pytest.raises(ValueError, match="--out is required"):
        config.check(collect.CollectConfig(sim=True))
    with pytest.raises(ValueError, match="--checkpoint is required"):
        config.check(plan.PlanConfig(sim=True))


@pytest.mark.parametrize("cls", STAGES, ids=lambda c: c.__name__)
def test_every_option_of_every_stage_has_help_and_shows_its_default(cls):
    text = config.parser(cls, "").format_help()
    for f, dest, flag, default, _ in config.options(cls()):
        assert f.metadata["help"].strip(), flag
        shown = default is not None and not isinstance(default, bool) and default not in ([], "")
        if shown:  # argparse wraps the help text: compare without the line breaks
            value = " ".join(map(str, default)) if isinstance(default, list) else default
            assert f"(default: {value})" in " ".join(text.split()), flag


def test_the_commands_users_type_still_parse_to_what_they_meant():
    p = config.parse(plan.PlanConfig, ["--robot", "/dev/ttyUSB0", "--checkpoint", "CKPT"])
    assert (p.robot, p.checkpoint, p.sim, p.planner.num_samples, p.jackal.speed) == ("/dev/ttyUSB0", "CKPT", False,
                                                                                      8192, 1.0)
    c = config.parse(collect.CollectConfig, ["--sim", "--policy", "random", "--km", "6", "--out", "data/random"])
    assert (c.sim, c.policy, c.km, c.out, c.monitor) == (True, "random", 6.0, "data/random", MonitorConfig())
    c = config.parse(collect.CollectConfig, ["--sim", "--policy", "land", "--checkpoint", "m", "--out", "d",
                                             "--monitor-miss", "0.3", "--num-samples", "64", "--no-fused-kernels"])
    assert c.monitor.miss == 0.3 and c.planner == PlannerConfig(num_samples=64, fused=False)
    e = config.parse(evaluate.EvaluateConfig, ["--sim", "--policy", "straight", "land=m"])
    assert e.policy == ["straight", "land=m"] and e.km == 2.3


def test_the_planners_options_are_its_fields_declared_once():
    options = {f.name for f in fields(PlannerConfig) if "help" in f.metadata}
    assert options == {"num_samples", "sigma", "beta", "gamma", "alpha", "goal", "code_cost", "fused"}
    text = subprocess.run([sys.executable, "plan.py", "--help"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "--num-samples NUM_SAMPLES" in text and "(default: 8192)" in text and "the LaND planner" in text


@dataclass
class Study:
    planner: PlannerConfig = nested(PlannerConfig, default=PlannerConfig(num_samples=1024))


def test_a_nested_config_can_carry_other_defaults():
    assert config.parse(Study, []).planner == PlannerConfig(num_samples=1024)
    assert "N, sampled action sequences (default: 1024)" in " ".join(config.parser(Study).format_help().split())
    assert config.argv(Study()) == [] and config.argv(Study(PlannerConfig())) == ["--num-samples", "8192"]
    assert Study().planner is not Study().planner
