"""Grasping by contact: a closing gripper whose pads both touch a body takes hold of it with a weld.

Friction grasps of light objects are fragile in MuJoCo at a 2 ms step; the workcell instead switches on a weld
equality (created inactive for every arm and graspable body) once a closing gripper has both pads in contact
with the body, at the relative pose they have then. The env checks at the end of each 100 ms control step, after
the pads have closed at full force: an object touched off-centre has been pushed by then (a Marker Cap cap 3.4 mm
off moved 3 cm, docs/learning.md). Opening the gripper releases it. A gripper that closes next to an object, not
on it, grasps nothing — grasp failures stay real.
"""

from __future__ import annotations

import mujoco
import numpy as np

from buds.sim.workcell import ARMS


class GraspManager:
    """Tracks which bodies each arm holds and switches the grasp welds.

    Args:
        model: compiled model containing welds named ``grasp/<arm>/<body>``.
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._weld: dict[tuple[str, str], int] = {}
        for i in range(model.neq):
            name = model.equality(i).name
            if name.startswith("grasp/"):
                _, arm, body = name.split("/", 2)
                self._weld[(arm, body)] = i
        self._pad_geoms = {arm: {model.geom(f"{arm}/pad_a").id, model.geom(f"{arm}/pad_b").id} for arm in ARMS}
        self._pad_a = {arm: model.geom(f"{arm}/pad_a").id for arm in ARMS}
        self._pad_b = {arm: model.geom(f"{arm}/pad_b").id for arm in ARMS}
        self._gripper_body = {arm: model.body(f"{arm}/gripper").id for arm in ARMS}
        self.held: dict[str, list[str]] = {arm: [] for arm in ARMS}

    @property
    def graspable(self) -> list[str]:
        return sorted({body for _, body in self._weld})

    def touching_both_pads(self, data: mujoco.MjData, arm: str) -> set[str]:
        """Graspable bodies in contact with both of ``arm``'s pads."""
        touch_a: set[int] = set()
        touch_b: set[int] = set()
        pa, pb = self._pad_a[arm], self._pad_b[arm]
        for k in range(data.ncon):
            c = data.contact[k]
            g1, g2 = c.geom[0], c.geom[1]
            for pad, other in ((g1, g2), (g2, g1)):
                if pad == pa and other >= 0:
                    touch_a.add(int(self.model.geom_bodyid[other]))
                elif pad == pb and other >= 0:
                    touch_b.add(int(self.model.geom_bodyid[other]))
        names = {self.model.body(b).name for b in touch_a & touch_b}
        return {n for n in names if (arm, n) in self._weld}

    def attach(self, data: mujoco.MjData, arm: str, bodies: list[str]) -> None:
        """Weld ``bodies`` to ``arm``'s gripper at their current relative pose."""
        g = self._gripper_body[arm]
        for body in bodies:
            eq = self._weld[(arm, body)]
            b = self.model.body(body).id
            # Weld data: anchor (3), pose of body2 (the object) in body1's (the gripper's) frame: pos (3),
            # quat (4), torque scale. (The reverse, body1 in body2's frame, only works for grasps whose relative
            # rotation is its own inverse, such as R_DOWN on an object that is not yawed.)
            R1 = data.xmat[g].reshape(3, 3)
            rel_pos = R1.T @ (data.xpos[b] - data.xpos[g])
            q_rel = np.empty(4)
            q1_inv = np.empty(4)
            mujoco.mju_negQuat(q1_inv, data.xquat[g])
            mujoco.mju_mulQuat(q_rel, q1_inv, data.xquat[b])
            self.model.eq_data[eq, 0:3] = 0.0
            self.model.eq_data[eq, 3:6] = rel_pos
            self.model.eq_data[eq, 6:10] = q_rel
            self.model.eq_data[eq, 10] = 1.0
            data.eq_active[eq] = 1
            if body not in self.held[arm]:
                self.held[arm].append(body)

    def release(self, data: mujoco.MjData, arm: str) -> None:
        """Let go of everything ``arm`` holds."""
        for body in self.held[arm]:
            data.eq_active[self._weld[(arm, body)]] = 0
        self.held[arm] = []

    def reset(self, data: mujoco.MjData) -> None:
        for arm in ARMS:
            self.release(data, arm)
