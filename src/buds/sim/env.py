"""The gymnasium environment of the bimanual workcell, base of every task.

Action ``Box(14)``, per physical arm (left, then right): Δ TCP position (3, world frame, m, |·| ≤ 0.05),
Δ TCP rotation (3, world axis-angle, rad, |·| ≤ 0.3), gripper (1; > 0 closes, ≤ 0 opens). One step is one 10 Hz
control step (50 physics steps of 2 ms). Observation ``Dict``: ``<camera>_rgb`` uint8 (H, W, 3) and
``<camera>_depth`` float32 (H, W) metres for each enabled camera, ``proprio`` float32 (14,) (per arm 6 joint
angles + gripper opening in m), ``ee_pose`` float32 (14,) (per arm TCP position + quaternion w, x, y, z, signed
to lie in the hemisphere of the gripper-down orientation so it never flips between steps), ``tcp_offset``
float32 (3,) (right TCP position minus left TCP position: the actor relative to what the stabilizer holds).
``info`` carries ``progress``, ``is_success``, ``oracle`` and per-arm command reports (clipping, IK residual).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from buds.errors import ConfigError, InvalidActionError, SimulationError, UnknownNameError
from buds.geometry.camera import CameraInfo
from buds.geometry.rotations import matrix_to_quat, quat_near
from buds.keys import CAMERAS, DEPTH, EE_POSE, PROPRIO, RGB, TCP_OFFSET, tcp_offset
from buds.sim import workcell
from buds.sim.controller import ArmController, StepReport, clip_delta
from buds.sim.grasp import GraspManager
from buds.sim.gripper import FINGER_TRAVEL_M, STROKE_M
from buds.sim.ik import ArmKinematics
from buds.sim.renderer import MAX_DEPTH_M, CameraRenderer
from buds.sim.task import Task, make_task
from buds.sim.ur16e import JOINT_NAMES

ARMS = workcell.ARMS
# Home configurations: TCP 0.3 m above the table, pointing down, elbows up (found once by IK).
HOME_Q = {
    "left": np.array([-1.994, 1.0234, -2.4401, 0.2357, -0.8701, -0.5672]),
    "right": np.array([1.9941, 2.1182, 2.4402, 2.9059, 0.8701, 0.5672]),
}
SUBSTEPS = int(round(1.0 / (workcell.CONTROL_HZ * workcell.TIMESTEP_S)))  # 50
_QUAT_DOWN = matrix_to_quat(workcell.R_DOWN)  # observed quaternions keep this one's sign (no flips at w = 0)
WAYPOINTS = 5  # IK waypoints along each control step's linear path
_ACTION_HIGH = np.array([0.05] * 3 + [0.3] * 3 + [1.0], dtype=np.float32)
# MuJoCo resets the simulation to its initial state when it raises one of these.
_RESET_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)
# Camera image sides (px). MuJoCo's offscreen framebuffer is limited by the GL driver (Mesa's EGL refuses sides
# above 8192 with "Offscreen framebuffer is not complete"); 4096 leaves room on every driver and far exceeds the
# paper's 640x480. Below 16 px no model input is left.
MIN_IMAGE_SIDE, MAX_IMAGE_SIDE = 16, 4096


def static_calibration(task: str, width: int, height: int, **task_kwargs: Any) -> dict[str, dict]:
    """``CameraInfo.to_dict()`` of each static camera (:data:`buds.keys.STATIC_CAMERAS`) of ``task`` at an image
    size of ``width`` x ``height``, without a renderer (no GL context: safe in a process that forks workers)."""
    from buds.keys import STATIC_CAMERAS

    spec = make_task(task, **task_kwargs)
    model = mujoco.MjModel.from_xml_string(workcell.build_xml(spec.xml()))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = {}
    for name in STATIC_CAMERAS:
        cid = model.camera(name).id
        w, h = camera_image_size(spec, name, width, height)
        info = CameraInfo.from_mujoco(name, float(model.cam_fovy[cid]), data.cam_xpos[cid], data.cam_xmat[cid], w, h)
        out[name] = info.to_dict()
    return out


def camera_image_size(task: Task, camera: str, width: int, height: int) -> tuple[int, int]:
    """The size ``camera`` renders at in an environment of ``width`` x ``height``: the keypoint camera may render
    larger (``Task.keypoint_min_width``)."""
    s = task.keypoint_image_scale(width) if camera == task.keypoint_camera else 1
    return check_image_size(s * width, s * height)


def check_image_size(width, height) -> tuple[int, int]:
    """``(width, height)`` as ints if both are whole numbers in ``[MIN_IMAGE_SIDE, MAX_IMAGE_SIDE]``.

    Raises:
        ConfigError: naming the bad side and the allowed range.
    """
    out = []
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"image {name}={value!r} must be a whole number of pixels")
        if not MIN_IMAGE_SIDE <= value <= MAX_IMAGE_SIDE:
            raise ConfigError(
                f"image {name}={value} px outside what the renderer supports: {MIN_IMAGE_SIDE}..{MAX_IMAGE_SIDE}"
            )
        out.append(int(value))
    return out[0], out[1]


class BudsEnv(gym.Env):
    """Two UR16e arms over a table, plus a task's objects.

    Args:
        task: a registered task name or a :class:`~buds.sim.task.Task` instance.
        variant: object variant (passed to the task when ``task`` is a name).
        cameras: cameras to observe; default: the task's keypoint and policy cameras.
        width, height: image size (default 160×120; the paper's 640×480 works too).
        depth: whether observations include depth images.
        render_mode: ``"rgb_array"`` renders the side camera.
        **task_kwargs: further task options (e.g. ``start="occluded"`` for Jacket Zip).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(workcell.CONTROL_HZ)}

    def __init__(
        self,
        task: str | Task = "workcell",
        variant: str = "train",
        cameras: tuple[str, ...] | None = None,
        width: int = 160,
        height: int = 120,
        depth: bool = True,
        render_mode: str | None = None,
        **task_kwargs: Any,
    ):
        self.task = make_task(task, variant=variant, **task_kwargs) if isinstance(task, str) else task
        if cameras is None:
            cameras = tuple(dict.fromkeys((self.task.keypoint_camera, *self.task.policy_cameras)))
        if render_mode not in (None, "rgb_array"):
            raise gym.error.Error(f"render_mode {render_mode!r} not supported; use None or 'rgb_array'")
        self.render_mode = render_mode
        self.width, self.height = check_image_size(width, height)
        self.use_depth = bool(depth)
        task_xml = self.task.xml()
        self.model = mujoco.MjModel.from_xml_string(workcell.build_xml(task_xml))
        self.data = mujoco.MjData(self.model)
        self.task.bind(self.model)
        self._part_rgba = None  # per group of the task's tinted_parts: (colour table, row, own colour), on first use
        # Every camera can be rendered on demand (render_camera); observations render only ``cameras``.
        self.renderer = CameraRenderer(self.model, self.width, self.height, CAMERAS)
        # The keypoint camera may render larger (Task.keypoint_min_width): its own renderer at that size.
        self.keypoint_scale = self.task.keypoint_image_scale(self.width)
        self._renderers = {}
        if self.keypoint_scale > 1:
            kp = self.task.keypoint_camera
            w, h = camera_image_size(self.task, kp, self.width, self.height)
            self._renderers[kp] = CameraRenderer(self.model, w, h, (kp,))
        for name in cameras:
            if name not in CAMERAS:
                raise UnknownNameError("camera", name, CAMERAS)
        self.cameras = tuple(cameras)
        self.grasp = GraspManager(self.model)
        self.arms = {
            arm: ArmController(ArmKinematics(*workcell.base_pose(arm), q_home=HOME_Q[arm]), HOME_Q[arm]) for arm in ARMS
        }
        # Ids resolved once.
        self._qadr = {arm: np.array([self.model.joint(f"{arm}/{j}").qposadr[0] for j in JOINT_NAMES]) for arm in ARMS}
        self._dofadr = {arm: np.array([self.model.joint(f"{arm}/{j}").dofadr[0] for j in JOINT_NAMES]) for arm in ARMS}
        self._act = {arm: np.array([self.model.actuator(f"{arm}/{j}").id for j in JOINT_NAMES]) for arm in ARMS}
        self._finger_q = {
            arm: np.array([self.model.joint(f"{arm}/finger_{s}").qposadr[0] for s in "ab"]) for arm in ARMS
        }
        self._finger_act = {arm: np.array([self.model.actuator(f"{arm}/finger_{s}").id for s in "ab"]) for arm in ARMS}
        self._tcp = {arm: self.model.site(f"{arm}/tcp").id for arm in ARMS}
        self._gripper_closed = {arm: False for arm in ARMS}
        self._closed = False
        self.steps = 0
        self._unstable_seen = 0  # MuJoCo's count of simulation resets at the last check (_check_stable)
        self.action_space = gym.spaces.Box(-np.tile(_ACTION_HIGH, 2), np.tile(_ACTION_HIGH, 2), dtype=np.float32)
        spaces: dict[str, gym.Space] = {}
        for cam in self.cameras:
            r = self._renderer(cam)
            spaces[f"{cam}_{RGB}"] = gym.spaces.Box(0, 255, (r.height, r.width, 3), dtype=np.uint8)
            if self.use_depth:
                spaces[f"{cam}_{DEPTH}"] = gym.spaces.Box(0.0, MAX_DEPTH_M, (r.height, r.width), np.float32)
        spaces[PROPRIO] = gym.spaces.Box(-7.0, 7.0, (14,), dtype=np.float32)
        spaces[EE_POSE] = gym.spaces.Box(-2.0, 2.0, (14,), dtype=np.float32)
        spaces[TCP_OFFSET] = gym.spaces.Box(-4.0, 4.0, (3,), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(spaces)

    # --- gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._closed:
            raise InvalidActionError("reset() after close(): this environment is closed; make a new one")
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)  # also zeroes MuJoCo's warning counts
        self._unstable_seen = 0
        self.grasp.reset(self.data)
        for arm in ARMS:
            self.arms[arm].reset()
            self.data.qpos[self._qadr[arm]] = HOME_Q[arm]
            self.data.ctrl[self._act[arm]] = HOME_Q[arm]
            self.data.ctrl[self._finger_act[arm]] = 0.0
            self._gripper_closed[arm] = False
        self.task.reset(self, self.np_random)
        mujoco.mj_forward(self.model, self.data)
        self._settle(25)
        self.task.after_reset(self)
        self.steps = 0
        self._last_progress = self.task.progress(self)
        return self._observation(), self._info({})

    def step(self, action):
        if self._closed:
            raise InvalidActionError("step() after close(): this environment is closed; make a new one")
        action = self._validate_action(action)
        reports = {}
        clipped_box = bool(np.any(np.abs(action) > np.tile(_ACTION_HIGH, 2) + 1e-6))
        action = np.clip(action, self.action_space.low, self.action_space.high).astype(float)
        for k, arm in enumerate(ARMS):
            a = action[7 * k : 7 * k + 7]
            dpos, drot, clipped_norm = clip_delta(a[:3], a[3:6])
            report = self.arms[arm].command_delta(dpos, drot)
            report.clipped_workspace |= clipped_norm or clipped_box
            reports[arm] = report
            self._set_gripper(arm, bool(a[6] > 0.0))
        self._advance(reports)
        self.steps += 1
        progress = self.task.progress(self)
        reward = float(progress - self._last_progress)
        self._last_progress = progress
        terminated = progress >= 1.0 - 1e-9
        truncated = self.steps >= self.task.max_steps
        return self._observation(), reward, terminated, truncated, self._info(reports)

    def render(self):
        if self.render_mode == "rgb_array":
            return self.renderer.rgb(self.data, "side")
        return None

    def close(self) -> None:
        if not self._closed:
            self.renderer.close()
            for r in self._renderers.values():
                r.close()
            self._closed = True

    # --- control used by tasks, roles and tests ------------------------------------------------------------
    def set_arm_target(self, arm: str, pos_world: np.ndarray, rot_world: np.ndarray | None = None) -> StepReport:
        """Set an absolute TCP target for ``arm`` (reached along a linear path by the next control steps)."""
        rot = self.arms[arm].target_rot if rot_world is None else rot_world
        return self.arms[arm].set_target(np.asarray(pos_world, dtype=float), rot)

    def step_targets(self, grip: dict[str, bool] | None = None) -> dict[str, StepReport]:
        """One control step towards the targets already set (no Δ); returns the arms' reports."""
        for arm, closed in (grip or {}).items():
            self._set_gripper(arm, closed)
        reports = {arm: StepReport() for arm in ARMS}
        self._advance(reports)
        self.steps += 1
        return reports

    def hold(self, arm: str, on: bool = True) -> None:
        """Switch ``arm``'s non-compliant hold mode (keep its TCP, and what it grasps, fixed under load)."""
        self.arms[arm].hold(on)

    def tcp_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """Measured TCP world position (3,) and rotation (3, 3)."""
        sid = self._tcp[arm]
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy()

    def gripper_opening(self, arm: str) -> float:
        """Distance between the pads (m): 0.085 open, 0 closed on nothing."""
        return float(STROKE_M - self.data.qpos[self._finger_q[arm]].sum())

    def tint_table(self, rgb: np.ndarray | None) -> None:
        """Multiply the table's colour by ``rgb`` (3,) in [0, 1] in every later image (``None``: its own colour).
        Only the appearance changes; physics does not read it."""
        material = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_MATERIAL, "table")
        self.model.mat_rgba[material, :3] = (1.0, 1.0, 1.0) if rgb is None else np.clip(rgb, 0.0, 1.0)

    def tint_parts(self, tints: list[np.ndarray | None] | None) -> None:
        """Colour each group of the task's ``tinted_parts`` (geoms or flexes) with its entry of ``tints`` (RGB (3,)
        in [0, 1]; ``None``, or ``tints`` ``None``: its own colour) in every later image. Only the appearance
        changes; physics does not read it."""
        if self._part_rgba is None:
            self._part_rgba = [[self._part(name) for name in group] for group in self.task.tinted_parts]
        tints = [None] * len(self._part_rgba) if tints is None else tints
        if len(tints) != len(self._part_rgba):
            raise ConfigError(f"tint_parts: {len(tints)} tints for {len(self._part_rgba)} groups of tinted parts")
        for group, rgb in zip(self._part_rgba, tints, strict=True):
            for table, index, own in group:
                table[index, :3] = own if rgb is None else np.clip(rgb, 0.0, 1.0)

    def _part(self, name: str) -> tuple[np.ndarray, int, np.ndarray]:
        """(colour table, row, own colour) of a geom or flex named ``name``."""
        for kind, table in ((mujoco.mjtObj.mjOBJ_GEOM, self.model.geom_rgba), (mujoco.mjtObj.mjOBJ_FLEX, self.model.flex_rgba)):  # fmt: skip
            index = mujoco.mj_name2id(self.model, kind, name)
            if index >= 0:
                return table, index, table[index, :3].copy()
        raise ConfigError(f"{type(self.task).__name__}.tinted_parts names {name!r}, which is no geom or flex")

    def camera(self, name: str) -> CameraInfo:
        """Calibration (``K``, ``T_world_cam``, ``width``, ``height``) of a camera at the current state."""
        if name not in self.renderer.cameras:
            raise UnknownNameError("camera", name, self.renderer.cameras)
        return self._renderer(name).info(self.data, name)

    def _renderer(self, name: str) -> CameraRenderer:
        return self._renderers.get(name, self.renderer)

    def render_camera(self, name: str, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) and, if asked, depth (H, W) of one camera now."""
        self.camera(name)  # validates the name
        return self._renderer(name).render(self.data, name, depth)

    # --- internals -----------------------------------------------------------------------------------------
    def _validate_action(self, action) -> np.ndarray:
        if np.iscomplexobj(action):
            raise InvalidActionError("action is complex; it must be real (14,), nothing was executed")
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidActionError(f"action must be a numeric array of shape (14,), got {type(action)}") from exc
        if arr.shape != (14,):
            raise InvalidActionError(
                f"action has shape {arr.shape}, expected (14,): per arm (left, right) Δpos 3, Δrot 3, gripper 1"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.flatnonzero(~np.isfinite(arr)).tolist()
            raise InvalidActionError(f"action has non-finite entries at indices {bad}; nothing was executed")
        return arr

    def _set_gripper(self, arm: str, closed: bool) -> None:
        if closed != self._gripper_closed[arm] and not closed:
            self.grasp.release(self.data, arm)
        self._gripper_closed[arm] = closed
        self.data.ctrl[self._finger_act[arm]] = FINGER_TRAVEL_M if closed else 0.0

    def _advance(self, reports: dict[str, StepReport]) -> None:
        per = SUBSTEPS // WAYPOINTS
        for w in range(1, WAYPOINTS + 1):
            frac = w / WAYPOINTS
            for arm in ARMS:
                tcp = self.data.site_xpos[self._tcp[arm]]
                self.data.ctrl[self._act[arm]] = self.arms[arm].waypoint(frac, tcp, reports[arm])
            self._physics(per)
        for arm in ARMS:
            self.arms[arm].finish_step()
            if self._gripper_closed[arm] and not self.grasp.held[arm]:
                touching = self.grasp.touching_both_pads(self.data, arm)
                chosen = self.task.select_grasp(self, arm, touching)
                if chosen:
                    self.grasp.attach(self.data, arm, chosen)
        self.task.on_control_step(self)

    def _physics(self, n: int) -> None:
        if self.task.needs_substep:
            for _ in range(n):
                mujoco.mj_step(self.model, self.data)
                self.task.on_substep(self)
        else:
            mujoco.mj_step(self.model, self.data, nstep=n)
        self._check_stable()

    def _unstable_count(self) -> int:
        return sum(int(self.data.warning[w].number) for w in _RESET_WARNINGS)

    def _check_stable(self) -> None:
        """Raise :class:`~buds.errors.SimulationError` if MuJoCo reset the simulation since the last check.

        On a NaN, infinite or huge qpos, qvel or qacc MuJoCo prints a warning, resets ``data`` to the model's
        initial state and goes on: every object back at its XML pose, mid-episode. An episode after that is not
        the episode any more, so it ends here, as an error of no part, instead of being scored.
        """
        count = self._unstable_count()
        if count == self._unstable_seen:
            return
        self._unstable_seen = count
        which = [mujoco.mjtWarning(w).name for w in _RESET_WARNINGS if self.data.warning[w].number]
        dof = max(int(self.data.warning[w].lastinfo) for w in _RESET_WARNINGS)
        raise SimulationError(
            f"{self.task.name}: the physics went unstable at step {self.steps} ({', '.join(which)} at DOF {dof}); "
            "MuJoCo reset the simulation, so this episode ends here"
        )

    def _settle(self, n_steps: int) -> None:
        self._physics(n_steps)

    def _observation(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        for cam in self.cameras:
            rgb, depth = self._renderer(cam).render(self.data, cam, self.use_depth)
            obs[f"{cam}_{RGB}"] = rgb
            if depth is not None:
                obs[f"{cam}_{DEPTH}"] = depth
        proprio, pose = [], []
        for arm in ARMS:
            proprio.extend(self.data.qpos[self._qadr[arm]])
            proprio.append(self.gripper_opening(arm))
            pos, rot = self.tcp_pose(arm)
            pose.extend(pos)
            pose.extend(quat_near(matrix_to_quat(rot), _QUAT_DOWN))
        obs[PROPRIO] = np.clip(np.array(proprio, dtype=np.float32), -7.0, 7.0)
        obs[EE_POSE] = np.array(pose, dtype=np.float32)
        obs[TCP_OFFSET] = tcp_offset(obs[EE_POSE])
        return obs

    def _info(self, reports: dict[str, StepReport]) -> dict[str, Any]:
        progress = float(self.task.progress(self))
        return {
            "progress": progress,
            "is_success": bool(progress >= 1.0 - 1e-9),
            "oracle": self.task.oracle(self),
            "arms": {arm: r.as_dict() for arm, r in reports.items()},
            "held": {arm: list(v) for arm, v in self.grasp.held.items()},
        }
