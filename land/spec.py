"""Robot and data constants shared by the simulator, the Jackal driver, the dataset and the model.

Numbers from the paper (III-A, IV) and the original code (reference.md).
"""

IMAGE_HEIGHT, IMAGE_WIDTH = 96, 192  # paper III-A: 96x192 RGB from a 170 deg camera
CAMERA_FOV_DEG = 170.0
STEP_M = 0.5  # a frame every dx = 0.5 m (paper IV)
TURN_LIMIT = 0.5  # heading change per step, rad, limits [-0.5, 0.5] (jackal_env_spec.py)
SPEED_MPS = 1.0  # forward speed; fps = SPEED_MPS / STEP_M
MAX_SPEED_MPS = 2.0  # the Jackal's top speed
FPS = round(SPEED_MPS / STEP_M)

# Why the safety monitor disengaged (paper Fig. 4), plus the lawn side of the sidewalk.
REASON_NONE, REASON_COLLISION, REASON_STREET, REASON_DRIVEWAY, REASON_LAWN, REASON_HUMAN = range(6)
REASON_NAMES = ("none", "collision", "street", "driveway", "lawn", "human")
