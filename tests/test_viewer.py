"""The live view: watching a drive never changes what the robot does."""

import torch

from land.drive import drive
from land.model import DisengagementModel, ModelConfig
from land.planner import Planner, PlannerConfig
from land.robot import SimRobot
from land.viewer import Viewer


class Logged:
    """The planner, its actions kept (as plan.py's Timed wraps it, candidate paths passed through)."""

    def __init__(self, planner: Planner):
        self.planner, self.turns, self.drawn = planner, [], 0
        self.reset = planner.reset

    def __call__(self, obs) -> float:
        self.turns.append(self.planner(obs))
        return self.turns[-1]

    def candidate_paths(self):
        self.drawn += 1
        return self.planner.candidate_paths()


def _drive(viewer_file=None) -> Logged:
    torch.manual_seed(0)
    model = DisengagementModel(ModelConfig(lstm=8, action_embedding=4, head=8))  # tiny and untrained
    policy = Logged(Planner(model, PlannerConfig(num_samples=64)))
    robot = SimRobot(seed=5)
    viewer = Viewer("test-viewer", robot, rrd=str(viewer_file)) if viewer_file else None
    robot.connect()
    drive(robot, policy, 20.0, viewer=viewer)  # 40 steps
    return policy


def test_the_viewer_does_not_change_the_drive(tmp_path):
    unwatched, watched = _drive(), _drive(tmp_path / "run.rrd")
    assert watched.drawn == len(watched.turns) == 40  # the candidate paths were drawn at every step
    assert (tmp_path / "run.rrd").exists()
    assert watched.turns == unwatched.turns
