"""Live view with rerun-sdk: the camera image, the sim's top-down view, the disengagements and, for
LaND, the candidate paths coloured by their predicted probability of disengagement (Fig. 8), with
that colour scale beside them.

`Viewer(spawn=True)` opens the rerun viewer; `Viewer(rrd="run.rrd")` writes a file to open later
with `rerun run.rrd` where there is no display. The timeline is the control step; the odometry (m)
and the heading change are plotted against it.
"""

from dataclasses import dataclass

import numpy as np

from .config import option
from .spec import REASON_NAMES

EXECUTED = (60, 140, 255)  # the executed plan's colour, outside the green-red scale


@dataclass
class ViewerConfig:
    """the live view (rerun-sdk)"""
    rerun: bool = option(False, "live view in the rerun viewer")
    rrd: str | None = option(None, "save the live view to this .rrd file instead (no display needed)")


def open_viewer(config: ViewerConfig, app: str, robot) -> "Viewer | None":
    return Viewer(app, robot, rrd=config.rrd, spawn=config.rerun) if config.rerun or config.rrd else None


def colours(prob: np.ndarray) -> np.ndarray:
    """Predicted probability of disengagement -> RGB uint8, green (0, safe) through yellow to red (1)."""
    prob = np.clip(np.asarray(prob, float), 0.0, 1.0)
    return np.stack([255 * np.minimum(1, 2 * prob), 255 * np.minimum(1, 2 * (1 - prob)), np.zeros_like(prob)],
                    -1).astype(np.uint8)


def colour_scale(width: int = 256, height: int = 56) -> np.ndarray:
    """The legend of `colours`: a bar from 0 to 1 with ticks at 0, 0.25, ..., 1, as an RGB image."""
    import cv2

    bar_h, img = 24, np.full((height, width, 3), 255, np.uint8)
    img[:bar_h] = colours(np.linspace(0, 1, width))[None]
    for p in (0.0, 0.25, 0.5, 0.75, 1.0):
        x = min(int(p * (width - 1)), width - 1)
        cv2.line(img, (x, bar_h), (x, bar_h + 5), (0, 0, 0), 1)
        label = f"{p:g}"
        (w, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
        cv2.putText(img, label, (min(max(x - w // 2, 0), width - w), bar_h + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "P(disengaged), mean over H", (4, height - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1,
                cv2.LINE_AA)
    return img


class Viewer:
    def __init__(self, app: str, robot=None, rrd: str | None = None, spawn: bool = False, every: int = 1):
        import rerun as rr

        self.rr, self.every, self.step, self.robot = rr, every, 0, robot
        rr.init(app, spawn=spawn and rrd is None)
        if rrd:
            rr.save(rrd)
        rr.log("legend/candidate_colour", rr.Image(colour_scale()), static=True)
        rr.log("legend/executed_plan", rr.TextDocument(f"the executed plan is drawn in blue {EXECUTED}"), static=True)
        rr.log("metrics/odometry_m", rr.SeriesLines(names="odometry (m)"), static=True)
        rr.log("metrics/heading_change", rr.SeriesLines(names="heading change (rad)"), static=True)
        rr.log("metrics/executed_p_disengage", rr.SeriesLines(names="executed plan: P(disengaged)"), static=True)

    def log_step(self, obs, turn: float, nxt, policy=None) -> None:
        rr = self.rr
        self.step += 1
        rr.set_time("step", sequence=self.step)
        rr.log("metrics/odometry_m", rr.Scalars(float(obs.odometry)))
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
        """Fig. 8: candidate paths (K, H+1, 2) in the robot frame, coloured by their predicted
        probability of disengagement (legend/candidate_colour); row 0, the executed plan, in blue."""
        rr = self.rr
        colour = colours(prob)
        rr.log("metrics/executed_p_disengage", rr.Scalars(float(prob[0])))
        project = getattr(self.robot, "project_to_camera", None)
        if project is not None:
            px = [project(p) for p in paths]
            rr.log("camera/candidates", rr.LineStrips2D(px[1:], colors=colour[1:], radii=0.4))
            rr.log("camera/executed", rr.LineStrips2D(px[:1], colors=[EXECUTED], radii=1.2))
        project = getattr(self.robot, "project_to_top_down", None)
        if project is not None:
            px = [project(p, obs.pose) for p in paths]
            rr.log("top_down/candidates", rr.LineStrips2D(px[1:], colors=colour[1:], radii=0.6))
            rr.log("top_down/executed", rr.LineStrips2D(px[:1], colors=[EXECUTED], radii=1.5))
