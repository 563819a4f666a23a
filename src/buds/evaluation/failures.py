"""Failure attribution of one episode from its event log and the simulator's oracle annotations.

Labels (the paper's parts): ``stabilize_point`` (ŵ^s: the stabilizer held, or tried to hold, a point outside the
valid region, or keypoints were refused until the episode ended), ``grasp`` (G: holds or actor grasps that caught
nothing until the episode ended), ``restabilize`` (f^r: a restabilize missed, the oracle asking for one, for however
few acting steps, and f^r not firing within ``tolerance_steps`` of the request's start; or a spurious one, fired
with no oracle request within ``tolerance_steps``), ``acting`` (π^a: everything else that fell short), and
``error`` (no part: an exception ended the episode). A command refused by the loop's checks
(:mod:`buds.runtime.guard`) is the fault of the part that produced it: the actor's action ``acting``, the
stabilizer's step or hold point ``stabilize_point``, an actor grasp point ``grasp``. The earliest fault in the
episode names the failure; a full success has none (``None``). Logs without any hold (Monolithic) are
``stabilize_point`` when the stabilizer never held a valid point, else ``acting``.

What ended the episode is read from ``EpisodeLog.end_cause`` (:class:`~buds.runtime.loop.EndCause`) and each
event's ``refused`` flag, never from the free-text notes.
"""

from __future__ import annotations

from typing import Any

from buds.runtime.loop import EndCause, EpisodeLog

LABELS = ("stabilize_point", "restabilize", "grasp", "acting", "error")
_REFUSED_BY_STATE = {"act": "acting", "stabilize": "stabilize_point", "pregrasp": "grasp"}
SUCCESS_PROGRESS = 1.0 - 1e-9


def _as_dicts(log: EpisodeLog | dict) -> tuple[list[dict[str, Any]], float, str]:
    d = log.to_dict() if isinstance(log, EpisodeLog) else log
    return d["events"], float(d.get("progress") or 0.0), str(d.get("end_cause", ""))


def _is_hold(e: dict) -> bool:
    return e["state"] == "stabilize" and e.get("success") is not None


def _hold_fault(e: dict, fatal: bool) -> str | None:
    """A hold at an invalid point is a fault; a hold that caught nothing only when it ended the episode."""
    a = e.get("annotations", {})
    in_region = a.get("point_in_region", a.get("stabilizer_in_region"))
    if in_region is False:
        return "stabilize_point"
    return "grasp" if not e["success"] and fatal else None


def _restab_faults(events: list[dict], tolerance_steps: int) -> list[int]:
    """Indices of events where f^r went wrong against the oracle: a request it missed (the first acting event of a
    run of acting steps in which the oracle asks for a restabilize, however short, with no f^r firing within
    ``tolerance_steps`` steps of the run's first; a request answered later than that is missed too), and a fire
    that was spurious (no oracle request within ``tolerance_steps`` steps of it)."""
    needed = [(e["step"], bool(e.get("annotations", {}).get("restabilize_needed"))) for e in events]
    fires = [e["step"] for e in events if e["state"] == "act" and e.get("restab")]
    faults = []
    in_request = False
    for i, e in enumerate(events):
        asks = e["state"] == "act" and needed[i][1]
        if asks and not in_request and not any(abs(f - e["step"]) <= tolerance_steps for f in fires):
            faults.append(i)  # a request f^r did not answer in time (a short one, before the actor moved on)
        if (
            e["state"] == "act"
            and e.get("restab")
            and not any(n for s, n in needed if abs(s - e["step"]) <= tolerance_steps)
        ):
            faults.append(i)  # spurious
        in_request = asks
    return sorted(faults)


def attribute_failure(log: EpisodeLog | dict, tolerance_steps: int = 5) -> str | None:
    """The failure label of one episode (``None`` for a full success); see the module docstring.

    Args:
        log: the episode's :class:`~buds.runtime.loop.EpisodeLog` or its ``to_dict()``.
        tolerance_steps: how many acting steps f^r may lag or lead the oracle.
    """
    events, progress, cause = _as_dicts(log)
    if progress >= SUCCESS_PROGRESS:
        return None
    if cause == EndCause.EXCEPTION.value:
        return "error"
    if cause == EndCause.COMMAND_REFUSED.value:
        refused = [e for e in events if e.get("refused") and e["state"] in _REFUSED_BY_STATE]
        return _REFUSED_BY_STATE[refused[-1]["state"]] if refused else "acting"
    if not any(_is_hold(e) for e in events):
        in_region = any(e.get("annotations", {}).get("stabilizer_in_region") for e in events)
        return "acting" if in_region else "stabilize_point"
    # Refusals and failed grasps that were retried successfully are not faults; those that ended the episode are.
    refused_fatal = cause == EndCause.KEYPOINT_REFUSED.value
    hold_fatal = cause == EndCause.HOLD_FAILED.value
    grasp_fatal = cause in (EndCause.GRASP_FAILED.value, EndCause.NO_GRASP_MODEL.value)
    faults: list[tuple[int, str]] = []
    for i, e in enumerate(events):
        if e["state"] in ("predict_keypoint", "restabilize") and e.get("refused"):
            if refused_fatal:
                faults.append((i, "stabilize_point"))
        elif _is_hold(e) and (label := _hold_fault(e, hold_fatal)):
            faults.append((i, label))
        elif e["state"] == "pregrasp" and e.get("success") is False and grasp_fatal:
            faults.append((i, "grasp"))
    if grasp_fatal and not any(lbl == "grasp" for _, lbl in faults):
        faults.append((len(events), "grasp"))
    faults += [(i, "restabilize") for i in _restab_faults(events, tolerance_steps)]
    return min(faults)[1] if faults else "acting"
