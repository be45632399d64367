"""Live view with rerun-sdk: the camera image, the sim's top-down view, the disengagements and, for
LaND, the candidate paths coloured by their predicted probability of disengagement (Fig. 8).

`Viewer(spawn=True)` opens the rerun viewer; `Viewer(rrd="run.rrd")` writes a file to open later
with `rerun run.rrd` where there is no display.
"""

import numpy as np

from .spec import REASON_NAMES


def add_arguments(parser) -> None:
    parser.add_argument("--rerun", action="store_true", help="live view in the rerun viewer")
    parser.add_argument("--rrd", help="save the live view to this .rrd file instead (no display needed)")


def from_args(args, app: str, robot) -> "Viewer | None":
    return Viewer(app, robot, rrd=args.rrd, spawn=args.rerun) if args.rerun or args.rrd else None


class Viewer:
    def __init__(self, app: str, robot=None, rrd: str | None = None, spawn: bool = False, every: int = 1):
        import rerun as rr

        self.rr, self.every, self.step, self.robot = rr, every, 0, robot
        rr.init(app, spawn=spawn and rrd is None)
        if rrd:
            rr.save(rrd)

    def log_step(self, obs, turn: float, nxt, policy=None) -> None:
        rr = self.rr
        self.step += 1
        rr.set_time("step", sequence=self.step)
        rr.set_time("odometry_m", duration=float(obs.odometry))  # metres shown on a timeline
        rr.log("metrics/heading_change", rr.Scalars(float(turn)))
        if nxt.disengaged:
            rr.log("events", rr.TextLog(f"disengaged: {REASON_NAMES[nxt.reason]} at {nxt.odometry:.1f} m",
                                        level=rr.TextLogLevel.WARN))
            rr.log("metrics/disengaged", rr.Scalars(1.0))
        if self.step % self.every:
            return
        rr.log("camera", rr.Image(obs.image).compress(jpeg_quality=85))
        top_down = getattr(self.robot, "top_down", None)
        if top_down is not None:
            rr.log("top_down", rr.Image(top_down()).compress(jpeg_quality=85))
        candidates = getattr(policy, "candidate_paths", None)  # LaND: the planner's candidates
        if candidates is not None and (paths := candidates()) is not None:
            self.log_paths(obs, *paths)

    def log_paths(self, obs, paths: np.ndarray, prob: np.ndarray) -> None:
        """Fig. 8: candidate paths (K, H+1, 2) in the robot frame, coloured green (safe) to red by
        their predicted probability of disengagement; row 0, the executed plan, highlighted."""
        rr = self.rr
        colour = np.stack([255 * prob, 255 * (1 - prob), np.zeros_like(prob)], 1).astype(np.uint8)
        project = getattr(self.robot, "project_to_camera", None)
        if project is not None:
            px = [project(p) for p in paths]
            rr.log("camera/candidates", rr.LineStrips2D(px[1:], colors=colour[1:], radii=0.4))
            rr.log("camera/executed", rr.LineStrips2D(px[:1], colors=[[60, 140, 255]], radii=1.2))
        project = getattr(self.robot, "project_to_top_down", None)
        if project is not None:
            px = [project(p, obs.pose) for p in paths]
            rr.log("top_down/candidates", rr.LineStrips2D(px[1:], colors=colour[1:], radii=0.6))
            rr.log("top_down/executed", rr.LineStrips2D(px[:1], colors=[[60, 140, 255]], radii=1.5))
