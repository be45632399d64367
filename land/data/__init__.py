"""Data: the one dataset format (schema.py), reading it (loader.py, and streaming.py for datasets bigger
than memory), writing it crash-safe (recorder.py), its image statistics (image_stats.py) and the
authors' real-robot rollouts (real_data.py). The names most code needs are here: `from land.data
import load, DatasetError`; the recorder (which imports lerobot's writer) is imported from its module."""

from .loader import Frames, load, stretches
from .schema import CARD, FEATURES, TASK, DatasetError, Frame, push_to_hub, read_info, scene_seeds

__all__ = ["CARD", "FEATURES", "TASK", "DatasetError", "Frame", "Frames", "load", "push_to_hub", "read_info",
           "scene_seeds", "stretches"]
