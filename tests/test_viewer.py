"""The live view: watching a drive never changes what the robot does."""

import torch

from land.drive import drive
from land.model import DisengagementModel, ModelConfig
from land.planner import Planner, PlannerConfig
from land.sim import SimRobot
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


def test_the_rrd_plots_odometry_in_metres_and_holds_the_colour_scale(tmp_path):
    import rerun as rr
    import rerun.dataframe as rd

    from land.viewer import colour_scale, colours

    _drive(tmp_path / "run.rrd")
    rr.disconnect()  # flushes the file
    rec = rd.load_recording(str(tmp_path / "run.rrd"))
    timelines = [c.name for c in rec.schema().index_columns()]
    assert "step" in timelines and "odometry_m" not in timelines  # odometry is a plotted value, not a clock
    odometry = rec.view(index="step", contents="/metrics/odometry_m").select().read_all()
    assert [v[0] for v in odometry.column("/metrics/odometry_m:Scalars:scalars").to_pylist()] == [
        0.5 * k for k in range(40)]
    p = rec.view(index="step", contents="/metrics/executed_p_disengage").select().read_all()
    p = [v[0] for v in p.column("/metrics/executed_p_disengage:Scalars:scalars").to_pylist()]
    assert len(p) == 40 and all(0 < v < 1 for v in p)
    entities = {str(c.entity_path) for c in rec.schema().component_columns()}
    assert {"/legend/candidate_colour", "/camera/candidates", "/top_down/candidates"} <= entities
    scale = colour_scale()
    assert (scale[0, 0] == colours(0.0)).all() and (scale[0, -1] == colours(1.0)).all()
    assert tuple(colours(0.0)) == (0, 255, 0) and tuple(colours(1.0)) == (255, 0, 0)
