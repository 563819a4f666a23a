"""The evaluated methods, each built from a models folder ``MODELS/<task>/<part>/`` (``buds train`` run folders).

| method | loads (under ``MODELS/<task>/``) | stabilizer | restab | actor |
|---|---|---|---|---|
| ``buds`` | ``keypoint``, ``grasp``\\*, ``restab``, ``acting`` | f^k → deproject → hold | f^r | π^a |
| ``bc-stabilizer`` | ``bc_stabilizer``, ``grasp``\\*, ``restab``, ``acting`` | BC-RNN Δxyz until the arrival oracle | f^r | π^a |
| ``no-restable`` | ``keypoint``, ``grasp``\\*, ``acting`` | f^k once | never | π^a |
| ``monolithic`` | ``monolithic`` | one BC-RNN, 14-D actions for both arms | — | — |
| ``buds-40demo`` | ``keypoint``, ``grasp``\\*, ``restab``, ``acting_40`` | f^k | f^r | π^a (40 demos) |
| ``buds-<N>demo`` | ``keypoint``, ``grasp``\\*, ``restab``, ``acting_<N>`` | f^k | f^r | π^a (the first N demos) |
| ``oracle`` | nothing | oracle point | oracle | scripted expert |
| ``oracle-pixels`` | nothing | oracle *pixel*, deprojected with depth | oracle | scripted expert |
| ``buds+oracle-<part>`` | ``buds``'s, less ``<part>`` | ``buds`` with exactly one learned part replaced by its oracle | | |

The four ablation methods (:data:`ABLATIONS`: ``buds+oracle-keypoint``, ``buds+oracle-grasp``,
``buds+oracle-restab``, ``buds+oracle-acting``) say by measurement which learned part holds a task back. Each
replaces one part by an oracle of the same output: f^k and f^g by the oracle *pixel* (deprojected with depth, as
the learned model's pixel is), f^r by the oracle "restabilize needed", π^a by the scripted expert (which tracks
simulator state across a restabilize, so π^a is not reset after one).

``buds-<N>demo`` is BUDS with π^a trained on the first N demonstrations (:func:`demos_of`, :func:`acting_part`):
``buds-40demo`` is Table 2's 40-Demo, and ``buds reproduce --demos`` evaluates one per N for its data-efficiency
curve. Only ``buds-40demo`` is listed in :data:`METHODS`; every N is accepted where a method name is
(:func:`check_method`).

``oracle-pixels`` is a diagnostic, not a paper row: the learned pipeline's geometric upper bound (a perfect f^k
and f^g still go through the depth image, so occlusion by an arm or a surface below the grasp height shows).

\\* ``grasp`` is optional: without it the actor must already hold its tool (a task whose oracle never reports
``actor_grasped = False``), otherwise the episode fails with "no grasp model".
BC-Stabilizer's policy may output 3-D (stabilizer Δxyz), 7-D (one arm's action; Δxyz used) or 14-D actions (the
stabilizer arm's Δxyz used).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from buds.errors import CheckpointError, UnknownNameError
from buds.policy.base import Components, Policy
from buds.policy.oracle import (
    ExpertActing,
    OracleArrival,
    OracleGraspPoint,
    OracleRestab,
    OracleStabilizePoint,
)
from buds.runtime.loop import LoopConfig
from buds.sim.env import ARMS, BudsEnv
from buds.sim.task import Task

ACTING_DEMOS = 20  # demonstrations of π^a in the ``acting`` folder (the paper's); ``acting_<N>`` holds N
DEMO_METHODS = "buds-<N>demo"  # how error messages and ``--help`` name the family of :func:`demos_of`


def demos_of(name: str) -> int | None:
    """N of ``buds-<N>demo`` (BUDS with π^a trained on the first N demonstrations, N ≥ 1); None for any other
    name."""
    match = re.fullmatch(r"buds-([1-9][0-9]*)demo", name)
    return int(match.group(1)) if match else None


def demo_method(n: int) -> str:
    """The method of BUDS with π^a trained on the first ``n`` demonstrations: ``buds`` for the paper's 20 (its
    ``acting`` folder), else ``buds-<n>demo``."""
    return "buds" if n == ACTING_DEMOS else f"buds-{n}demo"


def acting_part(n: int) -> str:
    """The models sub-folder of π^a trained on the first ``n`` demonstrations: ``acting`` for the paper's 20,
    else ``acting_<n>`` (``acting_40``: Table 2's 40-Demo)."""
    return "acting" if n == ACTING_DEMOS else f"acting_{n}"


# ``buds`` with one learned part replaced by its oracle: method name -> the part.
ABLATIONS = {
    "buds+oracle-keypoint": "keypoint",
    "buds+oracle-grasp": "grasp",
    "buds+oracle-restab": "restab",
    "buds+oracle-acting": "acting",
}
METHODS = (
    "buds",
    "bc-stabilizer",
    "no-restable",
    "monolithic",
    "buds-40demo",
    "oracle",
    "oracle-pixels",
    *ABLATIONS,
)
ORACLE_METHODS = ("oracle", "oracle-pixels")
# Sub-folders of MODELS/<task>/ each method needs (``grasp`` is optional everywhere).
MODEL_PARTS = {
    "buds": ("keypoint", "restab", "acting"),
    "bc-stabilizer": ("bc_stabilizer", "restab", "acting"),
    "no-restable": ("keypoint", "acting"),
    "monolithic": ("monolithic",),
    "buds-40demo": ("keypoint", "restab", acting_part(40)),
    "oracle": (),
    "oracle-pixels": (),
    **{m: tuple(p for p in ("keypoint", "restab", "acting") if p != part) for m, part in ABLATIONS.items()},
}
OPTIONAL_PARTS = ("grasp",)


def check_method(name: str) -> str:
    """``name`` if it is a method (one of :data:`METHODS` or ``buds-<N>demo``); else an error listing them."""
    if name not in METHODS and demos_of(name) is None:
        raise UnknownNameError("method", name, (*METHODS, DEMO_METHODS))
    return name


def model_parts(name: str) -> tuple[str, ...]:
    """The sub-folders of ``MODELS/<task>/`` method ``name`` loads (:data:`MODEL_PARTS`; ``buds-<N>demo``:
    ``buds``'s with ``acting_<N>``)."""
    n = demos_of(check_method(name))
    return MODEL_PARTS[name] if n is None else ("keypoint", "restab", acting_part(n))


@dataclass
class Method:
    """A method with its learned models loaded (once per worker); :meth:`components` binds it to an episode.

    Attributes:
        name: one of :data:`METHODS`, or ``buds-<N>demo``.
        task: the task the models were trained for.
        learned: the loaded components by part name (``keypoint``, ``grasp``, ``restab``, ``acting``,
            ``bc_stabilizer``, ``monolithic``).
        loop_config: limits for :class:`~buds.runtime.loop.StabilizeActLoop`.
        restab_threshold: f^r's decision threshold; ``None``: the classifier's own (validation-chosen).
    """

    name: str
    task: Task
    learned: dict[str, object] = field(default_factory=dict)
    loop_config: LoopConfig = field(default_factory=LoopConfig)
    restab_threshold: float | None = None

    @property
    def is_direct(self) -> bool:
        """Monolithic: no stabilize/act loop, one 14-D policy."""
        return self.name == "monolithic"

    def cameras(self) -> tuple[str, ...]:
        """Cameras the environment renders every step: those of the models that read every step (f^r, the
        policies). The keypoint camera, which f^k and f^g read only when they look, is rendered then
        (:class:`~buds.runtime.sim_robot.OnDemandObservation`), unless one of those models reads it too."""
        cams: list[str] = []
        for part in self.learned.values():
            cams.extend(getattr(part, "cameras", ()))
        return tuple(dict.fromkeys(cams))

    def _threshold(self) -> float:
        if self.restab_threshold is not None:
            return float(self.restab_threshold)
        return float(getattr(self.learned.get("restab"), "threshold", 0.5))

    def direct_policy(self) -> Policy:
        return self.learned["monolithic"]

    def components(self, env: BudsEnv, rng: np.random.Generator) -> Components:
        """The loop's components for one episode in ``env`` (oracles bind to it; ``rng`` feeds the expert)."""
        L = self.learned
        if self.name in ORACLE_METHODS:
            pixels = self.name == "oracle-pixels"
            return Components(
                acting=ExpertActing(env, env.task.make_actor_expert(rng, noise=0.0)),
                keypoint=OracleStabilizePoint(env, pixels),
                grasp=OracleGraspPoint(env, pixels),
                restab=OracleRestab(env),
            )
        bc = self.name == "bc-stabilizer"
        oracle = ABLATIONS.get(self.name)
        return Components(
            acting=ExpertActing(env, env.task.make_actor_expert(rng, noise=0.0)) if oracle == "acting" else L["acting"],
            keypoint=None if bc else OracleStabilizePoint(env, True) if oracle == "keypoint" else L["keypoint"],
            grasp=OracleGraspPoint(env, True) if oracle == "grasp" else L.get("grasp"),
            restab=OracleRestab(env) if oracle == "restab" else L.get("restab"),
            stabilizer_policy=L["bc_stabilizer"] if bc else None,
            arrival=OracleArrival(env) if bc else None,
            restab_threshold=self._threshold(),
        )


def _stabilizer_dims(task: Task, action_dim: int) -> slice:
    if action_dim == 14:
        k = ARMS.index(task.stabilizer_arm)
        return slice(7 * k, 7 * k + 3)
    return slice(0, 3)


def load_method(name: str, models_dir: str | Path | None, task: Task, loop_config: LoopConfig | None = None) -> Method:
    """Load ``name``'s models from ``models_dir/<task.name>/``.

    Raises:
        UnknownNameError: unknown method. CheckpointError: a needed folder is missing or holds the wrong model.
    """
    parts = model_parts(name)
    loop_config = loop_config or LoopConfig()
    if name in ORACLE_METHODS:
        # The loop settings of scripted episodes (data collection): the expert tracks sim state across a
        # restabilize, the exact oracle f^r fires on its first positive step; oracle world points need no clear
        # view (oracle pixels do).
        scripted = {"reset_after_restab": False, "restab_consecutive": 1, "clear_view": name != "oracle"}
        return Method(name, task, {}, replace(loop_config, **scripted))
    if not models_dir:
        raise CheckpointError(f"method {name!r} needs trained models: pass --models DIR (layout DIR/<task>/<part>/)")
    root = Path(models_dir) / task.name
    missing = [p for p in parts if not (root / p / "config.json").exists()]
    if missing:
        raise CheckpointError(
            f"method {name!r} needs {', '.join(str(root / p) for p in missing)} (each a `buds train` run folder "
            f"with model.safetensors + config.json)"
        )
    if ABLATIONS.get(name) == "acting":  # the expert keeps its state across a restabilize
        loop_config = replace(loop_config, reset_after_restab=False)
    from buds.policy.learned import load_bc_policy, load_point_model, load_restab  # torch, once a model loads

    learned: dict[str, object] = {}
    if name == "monolithic":
        learned["monolithic"] = load_bc_policy(root / "monolithic", (14,))
        return Method(name, task, learned, loop_config)
    acting = [p for p in parts if p.startswith("acting")]  # acting or acting_<N>
    if acting:
        learned["acting"] = load_bc_policy(root / acting[0], (3,))
    if (root / "grasp" / "config.json").exists() and ABLATIONS.get(name) != "grasp":
        learned["grasp"] = load_point_model(root / "grasp", task.keypoint_camera)
    if "restab" in parts:
        learned["restab"] = load_restab(root / "restab")
    if "keypoint" in parts:
        learned["keypoint"] = load_point_model(root / "keypoint", task.keypoint_camera)
    if name == "bc-stabilizer":
        policy = load_bc_policy(root / "bc_stabilizer", (3, 7, 14))
        policy.dims = _stabilizer_dims(task, policy.action_dim)
        learned["bc_stabilizer"] = policy
    return Method(name, task, learned, loop_config)


__all__ = [
    "ABLATIONS",
    "ACTING_DEMOS",
    "DEMO_METHODS",
    "METHODS",
    "MODEL_PARTS",
    "ORACLE_METHODS",
    "OPTIONAL_PARTS",
    "Method",
    "acting_part",
    "check_method",
    "demo_method",
    "demos_of",
    "load_method",
    "model_parts",
]
