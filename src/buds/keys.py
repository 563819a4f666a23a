"""Observation and dataset key names, in one place (LeRobot style)."""

RGB = "rgb"
DEPTH = "depth"
PROPRIO = "proprio"
EE_POSE = "ee_pose"
TCP_OFFSET = (
    "tcp_offset"  # right TCP position minus left TCP position (m, world frame): where the arms are to each other
)

CAMERAS = ("overhead", "side", "wrist")
STATIC_CAMERAS = ("overhead", "side")  # mounted on the world: one calibration holds for a whole rollout
ARMS = ("left", "right")


def arm_slice(arm: str) -> slice:
    """The 7 entries of ``arm`` in a 14-D per-arm vector (``ee_pose``: position 3 + quaternion 4; an action:
    Δ position 3 + Δ rotation 3 + gripper 1), left arm first."""
    k = ARMS.index(arm)
    return slice(7 * k, 7 * k + 7)


def tcp_offset(ee_pose):
    """:data:`TCP_OFFSET` of ``ee_pose`` (..., 14): the right TCP position minus the left one (..., 3), in m."""
    return ee_pose[..., 7:10] - ee_pose[..., 0:3]


def image_key(camera: str) -> str:
    """Dataset key of a camera's RGB image, e.g. ``overhead_rgb`` (robomimic's ``<camera>_image`` style)."""
    return f"{camera}_{RGB}"


def depth_key(camera: str) -> str:
    """Dataset key of a camera's metric depth image, e.g. ``overhead_depth``."""
    return f"{camera}_{DEPTH}"


# --- dataset layout (buds.data) -------------------------------------------------------------------------
# Episode files follow robomimic: data/demo_N/{obs/<key>, actions, rewards, dones}, attrs num_samples;
# data attrs env_args (JSON) and total; mask/train and mask/valid list demo names.
DATA = "data"
OBS = "obs"
ACTIONS = "actions"
REWARDS = "rewards"
DONES = "dones"
NUM_SAMPLES = "num_samples"
ENV_ARGS = "env_args"
TOTAL = "total"
MASK = "mask"
TRAIN = "train"
VALID = "valid"
DEMO_PREFIX = "demo_"
FILE_KIND = "buds_kind"  # root attribute: one of FILE_KINDS
FILE_KINDS = ("episodes", "keypoints", "restab")
CODE_VERSION = "buds_version"
VERSIONS = "versions"  # root attribute: JSON of buds.provenance.versions() (commit, mujoco, torch, numpy)
# Keypoint sets: data/sample_N/{image, keypoint, depth, region, point_world, K, T_world_cam}
SAMPLE_PREFIX = "sample_"
IMAGE = "image"
KEYPOINT = "keypoint"
REGION = "region"
POINT_WORLD = "point_world"
INTRINSICS = "K"
T_WORLD_CAM = "T_world_cam"
CAMERA = "camera"
TASK = "task"
EPISODE = "episode"
SEED = "seed"
# Restab sets: data/episode_N/{<camera>_rgb (T,H,W,3), label (T,), step (T,)}
EPISODE_PREFIX = "episode_"
LABEL = "label"
STEP = "step"
