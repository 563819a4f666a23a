"""``buds bench sim``: how fast the simulator runs here (control steps with the task's cameras, physics, IK, render)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from buds.sim import workcell


@dataclass(frozen=True)
class SimBenchConfig:
    """Args of :func:`run`: task, image size, number of timed control steps, seed."""

    task: str = "workcell"
    width: int = 160
    height: int = 120
    steps: int = 60
    seed: int = 0
    variant: str = "train"


def run(config: SimBenchConfig) -> dict:
    """Time the simulator; returns the JSON-ready figures (medians over repeated chunks)."""
    from buds.sim.env import BudsEnv

    probe = BudsEnv(config.task, variant=config.variant, cameras=())
    cameras = tuple(probe.task.policy_cameras)
    probe.close()
    env = BudsEnv(config.task, variant=config.variant, cameras=cameras, width=config.width, height=config.height)
    try:
        env.reset(seed=config.seed)
        rng = np.random.default_rng(config.seed)
        # Small random motions around home, grippers open: exercises IK, physics and rendering.
        actions = rng.uniform(-0.3, 0.3, size=(config.steps, 14)).astype(np.float32) * env.action_space.high
        actions[:, 6::7] = -1.0
        chunk_rates = []
        for chunk in np.array_split(np.arange(config.steps), 3):
            t0 = time.perf_counter()
            for i in chunk:
                env.step(actions[i])
            chunk_rates.append(len(chunk) / (time.perf_counter() - t0))
        data = env.data
        t0 = time.perf_counter()
        n_physics = 500
        mujoco.mj_step(env.model, data, nstep=n_physics)
        physics_rate = n_physics / (time.perf_counter() - t0)
        render_ms = []
        for _ in range(10):
            for cam in cameras:
                t0 = time.perf_counter()
                env.renderer.render(data, cam, depth=True)
                render_ms.append((time.perf_counter() - t0) * 1000)
        ik_ms = []
        for arm in workcell.ARMS:
            ctl = env.arms[arm]
            for _ in range(20):
                t0 = time.perf_counter()
                for w in range(1, 6):  # one control step solves one IK per waypoint
                    ctl.kin.solve(ctl.q_cmd, ctl.target_pos + 0.002 * w, ctl.target_rot, max_iters=8)
                ik_ms.append((time.perf_counter() - t0) * 1000)
    finally:
        env.close()
    return {
        "task": config.task,
        "cameras": list(cameras),
        "image_size": [config.width, config.height],
        "control_steps_per_s": float(np.median(chunk_rates)),
        "physics_steps_per_s": float(physics_rate),
        "realtime_factor": float(physics_rate * workcell.TIMESTEP_S),
        "render_ms_per_frame": float(np.median(render_ms)),
        "ik_ms_per_step": float(np.median(ik_ms) * 2),  # both arms
    }
