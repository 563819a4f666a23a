"""Failure attribution on constructed event logs: one log per label."""

from __future__ import annotations

from buds.evaluation.failures import attribute_failure
from buds.runtime.loop import EndCause, EpisodeLog, StepEvent


def ev(step, state, **kw) -> StepEvent:
    ann = kw.pop("ann", {})
    return StepEvent(step=step, state=state, annotations=ann, **kw)


def good_start() -> list[StepEvent]:
    return [
        ev(0, "predict_keypoint", keypoint_px=[10.0, 10.0], point_world=[0.0, 0.5, 0.0], success=True),
        ev(8, "stabilize", point_world=[0.0, 0.5, 0.0], success=True, ann={"point_in_region": True}),
    ]


def acts(start, n, needed=False, restab=False) -> list[StepEvent]:
    return [ev(start + i, "act", restab=restab, ann={"restabilize_needed": needed}) for i in range(n)]


def make(events, progress, cause=EndCause.BUDGET, final="failed") -> EpisodeLog:
    return EpisodeLog(events=events, final_state=final, end_cause=cause.value, reason="(free text)", progress=progress)


def test_full_success_has_no_failure():
    assert attribute_failure(make(good_start() + acts(9, 5), 1.0, EndCause.DONE, "done")) is None


def test_acting_when_nothing_else_went_wrong():
    assert attribute_failure(make(good_start() + acts(9, 30), 0.4)) == "acting"


def test_stabilize_point_outside_region():
    events = good_start()
    events[1].annotations["point_in_region"] = False
    assert attribute_failure(make(events + acts(9, 30), 0.2)) == "stabilize_point"


def test_stabilize_point_when_keypoints_refused_to_the_end():
    events = [ev(i, "predict_keypoint", success=False, refused=True, note="refused: no depth") for i in range(3)]
    events.append(ev(3, "failed", note="3 stabilizing keypoints refused; last: ..."))
    log = make(events, 0.0, EndCause.KEYPOINT_REFUSED)
    assert attribute_failure(log) == "stabilize_point"


def test_a_recovered_refusal_is_not_a_fault():
    events = [ev(0, "predict_keypoint", success=False, refused=True, note="refused: no depth")] + good_start()
    assert attribute_failure(make(events + acts(9, 30), 0.5)) == "acting"


def test_restabilize_missed():
    events = good_start() + acts(9, 10) + acts(19, 20, needed=True)
    assert attribute_failure(make(events, 0.33)) == "restabilize"


def test_restabilize_lag_within_tolerance_is_fine():
    events = good_start() + acts(9, 10) + acts(19, 3, needed=True) + acts(22, 1, needed=True, restab=True)
    events += [ev(23, "restabilize", success=True), ev(30, "stabilize", success=True, ann={"point_in_region": True})]
    events += acts(31, 20)
    assert attribute_failure(make(events, 0.66)) == "acting"


def test_a_short_request_f_r_did_not_answer_is_missed():
    # The oracle asks for 3 steps (Cut Vegetable's clear-blade window after a lift), then the actor moves on.
    events = good_start() + acts(9, 10) + acts(19, 3, needed=True) + acts(22, 20)
    assert attribute_failure(make(events, 0.33)) == "restabilize"
    answered = good_start() + acts(9, 10) + acts(19, 3, needed=True) + acts(22, 2) + acts(24, 1, restab=True)
    answered += [ev(25, "restabilize", success=True), ev(30, "stabilize", success=True, ann={"point_in_region": True})]
    assert attribute_failure(make(answered + acts(31, 20), 0.66)) == "acting"  # 5 steps after: within tolerance
    late = good_start() + acts(9, 10) + acts(19, 8, needed=True) + acts(27, 1, needed=True, restab=True)
    late += [ev(28, "restabilize", success=True), ev(30, "stabilize", success=True, ann={"point_in_region": True})]
    assert attribute_failure(make(late + acts(31, 20), 0.66)) == "restabilize"  # 8 steps late


def test_restabilize_spurious():
    events = good_start() + acts(9, 10) + acts(19, 1, restab=True) + acts(20, 20)
    assert attribute_failure(make(events, 0.33)) == "restabilize"


def test_grasp_failed_actor_grasp():
    events = good_start() + [ev(9, "pregrasp", success=False, note="nothing between the pads")] * 2
    assert attribute_failure(make(events, 0.0, EndCause.GRASP_FAILED)) == "grasp"


def test_grasp_failed_hold_at_valid_point():
    events = good_start()[:1] + [
        ev(8, "stabilize", point_world=[0, 0.5, 0], success=False, ann={"point_in_region": True}),
        ev(20, "stabilize", point_world=[0, 0.5, 0], success=False, ann={"point_in_region": True}),
    ]
    assert attribute_failure(make(events, 0.0, EndCause.HOLD_FAILED)) == "grasp"


def test_earliest_fault_wins():
    events = good_start() + acts(9, 1, restab=True) + [ev(12, "pregrasp", success=False)]
    assert attribute_failure(make(events, 0.0, EndCause.GRASP_FAILED)) == "restabilize"


def test_monolithic_logs():
    never = [ev(i, "act", ann={"stabilizer_in_region": False}) for i in range(10)]
    assert attribute_failure(make(never, 0.0)) == "stabilize_point"
    held = never + [ev(10, "act", ann={"stabilizer_in_region": True})]
    assert attribute_failure(make(held, 0.1)) == "acting"


def test_accepts_dicts():
    log = make(good_start() + acts(9, 30), 0.4)
    assert attribute_failure(log.to_dict()) == "acting"


def test_refused_commands_and_exceptions_have_their_own_labels():
    refused_act = good_start() + acts(9, 3) + [ev(12, "act", refused=True, note="actor action refused: NaN")]
    assert attribute_failure(make(refused_act, 0.1, EndCause.COMMAND_REFUSED)) == "acting"
    refused_hold = good_start()[:1] + [ev(8, "stabilize", refused=True, note="hold point refused")]
    assert attribute_failure(make(refused_hold, 0.0, EndCause.COMMAND_REFUSED)) == "stabilize_point"
    assert attribute_failure(make(good_start() + acts(9, 3), 0.1, EndCause.EXCEPTION)) == "error"


def test_notes_are_not_parsed():
    """A note that reads like a refusal is not one: only the ``refused`` flag and ``end_cause`` count."""
    events = [ev(i, "predict_keypoint", success=False, note="refused: looks like text") for i in range(3)]
    events += good_start() + acts(9, 30)
    assert attribute_failure(make(events, 0.5, EndCause.BUDGET)) == "acting"
