import os
import sys
from pathlib import Path

os.environ["HF_HUB_OFFLINE"] = "1"  # tests never download anything
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
