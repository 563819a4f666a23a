"""A probe task with the full oracle interface: the stabilizer holds a box, the actor descends 10 cm.

Progress grows with the actor's descent while the box is held; at half way the oracle asks for one restabilize
(satisfied once the stabilizer has let go and held again).
"""

from __future__ import annotations

import numpy as np
import pytest

from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.sim.oracle import Oracle
from buds.sim.scripted import ActorExpert
from buds.sim.task import Task, register_task
from buds.sim.workcell import TaskXml
from buds.training.checkpoint import save_checkpoint
from buds.training.config import preset_config

DESCENT_M = 0.1


class DescendExpert(ActorExpert):
    def action(self, env) -> np.ndarray:
        return self._noisy(np.array([0.0, 0.0, -0.01]), 0.01)


@register_task("probe_box")
class ProbeBox(Task):
    """A box at a seeded position; stabilize by grasping it, act by moving the actor down (test-only task)."""

    max_steps = 150
    policy_cameras = ("overhead",)

    def xml(self) -> TaskXml:
        return TaskXml(
            worldbody='<body name="box" pos="-0.1 0.5 0.03"><freejoint name="box"/>'
            '<geom type="box" size="0.02 0.05 0.03" mass="0.3" rgba="0.8 0.2 0.2 1" class="object"/></body>',
            graspable=("box",),
        )

    def bind(self, model) -> None:
        self.box_qpos = model.joint("box").qposadr[0]
        self.box_body = model.body("box").id

    def reset(self, env, rng: np.random.Generator) -> None:
        env.data.qpos[self.box_qpos : self.box_qpos + 2] = [rng.uniform(-0.15, -0.05), rng.uniform(0.45, 0.55)]
        self._best, self._half, self._released = 0.0, False, False

    def after_reset(self, env) -> None:
        self.z0 = float(env.tcp_pose(self.actor_arm)[0][2])

    def _held(self, env) -> bool:
        return "box" in env.grasp.held[self.stabilizer_arm]

    def on_control_step(self, env) -> None:
        if self._held(env):
            z = float(env.tcp_pose(self.actor_arm)[0][2])
            self._best = max(self._best, float(np.clip((self.z0 - z) / DESCENT_M, 0.0, 1.0)))
        self._half |= self._best >= 0.5
        self._released |= self._half and not self._held(env)

    def progress(self, env) -> float:
        return self._best

    def in_stabilize_region(self, env, points_world) -> np.ndarray:
        pts = np.atleast_2d(points_world)
        box = env.data.xpos[self.box_body]
        return np.linalg.norm(pts[:, :2] - box[:2], axis=1) < 0.02

    def oracle(self, env) -> Oracle:
        box = env.data.xpos[self.box_body].copy()
        px, _ = env.camera(self.keypoint_camera).project(box[None])
        tcp, _ = env.tcp_pose(self.stabilizer_arm)
        return Oracle(
            stabilize_point_world=box,
            stabilize_point_px=px[0],
            poor_point_world=box + np.array([0.0, 0.2, 0.0]),
            restabilize_needed=bool(self._half and not self._released),
            actor_grasp_world=box,
            actor_grasp_px=px[0],
            actor_grasped=True,
            stabilizer_grasped=self._held(env),
            stabilizer_in_region=bool(self._held(env) and self.in_stabilize_region(env, tcp[None])[0]),
            subtask=0,
            actor_release=False,
        )

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0) -> DescendExpert:
        return DescendExpert(rng, noise)


# --- a tiny models folder of untrained checkpoints (for the CLI and method tests) -----------------------
MODELS_TASK = "workcell"
SIZE = (64, 48)


def _bc(action_dim: int) -> BCRNN:
    return BCRNN(
        BCRNNConfig(
            cameras=("overhead",),
            proprio_keys=("ee_pose",),
            proprio_dim=14,
            action_dim=action_dim,
            image_size=SIZE,
            rnn_hidden=16,
            rnn_layers=1,
            seq_len=5,
            num_modes=2,
        )
    )


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    parts = {
        "keypoint": ("keypoint", KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=SIZE))),
        "grasp": ("grasp", KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=SIZE))),
        "restab": ("restab", RestabClassifier(ClassifierConfig(depth=18, cameras=("overhead",), image_size=SIZE))),
        "acting": ("acting", _bc(3)),
        "acting_40": ("acting", _bc(3)),
        "bc_stabilizer": ("bc-stabilizer", _bc(14)),
        "monolithic": ("monolithic", _bc(14)),
    }
    for folder, (kind, model) in parts.items():
        out = root / MODELS_TASK / folder
        save_checkpoint(out, model.eval(), preset_config(kind, "quick", data="synthetic.hdf5", out=str(out)))
    return root
