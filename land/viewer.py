"""Live view with rerun-sdk: the camera image, the sim's top-down view, the disengagements and, for
LaND, the candidate paths coloured by their predicted probability of disengagement (Fig. 8).

`Viewer(spawn=True)` opens the rerun viewer; `Viewer(rrd="run.rrd")` writes a file to open later
with `rerun run.rrd` where there is no display.
"""

import numpy as np

from .spec import REASON_NAMES


class Viewer:
    def __init__(self, app: str, rrd: str | None = None, spawn: bool = False, every: int = 1):
        import rerun as rr

        self.rr, self.every, self.step = rr, every, 0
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
        rr.log("camera", rr.Image(obs.image))
        top = getattr(policy, "top_down", None) or getattr(self, "top_down", None)
        if top is not None:
            rr.log("top_down", rr.Image(top()))
        paths = getattr(policy, "last_paths", None)  # LaND: candidate paths and their probabilities
        if paths is not None:
            self.log_paths(*paths)

    def log_paths(self, camera_px: np.ndarray, top_px: np.ndarray | None, prob: np.ndarray, best: int) -> None:
        """Candidate paths (K, H+1, 2) in camera (and top-down) pixels, coloured green -> red by prob."""
        rr = self.rr
        colour = np.stack([255 * prob, 255 * (1 - prob), np.zeros_like(prob)], 1).astype(np.uint8)
        rr.log("camera/candidates", rr.LineStrips2D(camera_px, colors=colour, radii=0.4))
        rr.log("camera/executed", rr.LineStrips2D(camera_px[best:best + 1], colors=[[80, 160, 255]], radii=1.2))
        if top_px is not None:
            rr.log("top_down/candidates", rr.LineStrips2D(top_px, colors=colour, radii=0.6))
            rr.log("top_down/executed", rr.LineStrips2D(top_px[best:best + 1], colors=[[80, 160, 255]], radii=1.5))
