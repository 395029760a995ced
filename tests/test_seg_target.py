"""sunkit.seg.target: the target head among several, and the disc edge that belongs to it."""

import numpy as np
import pytest

from sunkit.errors import MeasurementError, ValidationError
from sunkit.seg.result import SegResult
from sunkit.seg.target import TargetRule, choose_head, select_target_instances

H, W = 240, 320
FX = FY = 300.0
CX, CY = (W - 1) / 2, (H - 1) / 2


def _scene(heads, edges=()):
    """A result and a depth image: ``heads`` and ``edges`` as (x1, y1, x2, y2, depth_mm, score)."""
    dets = [(0, h) for h in heads] + [(1, e) for e in edges]
    dets.sort(key=lambda d: -d[1][5])
    depth = np.full((H, W), 3000.0)
    inst = np.zeros((len(dets), H, W), bool)
    for k, (_, (x1, y1, x2, y2, z, _s)) in enumerate(dets):
        inst[k, y1:y2, x1:x2] = True
        depth[y1:y2, x1:x2] = z
    boxes = np.array([d[1][:4] for d in dets], float)
    scores = np.array([d[1][5] for d in dets], float)
    classes = np.array([d[0] for d in dets], np.int64)
    return SegResult.from_detections(inst, boxes, scores, classes, 2, "best"), depth


def test_the_central_head_is_the_target_not_the_highest_scoring_neighbour():
    # the neighbour off to the left scores higher; the target sits on the optical axis
    res, depth = _scene([(10, 90, 70, 150, 900.0, 0.95), (130, 90, 190, 150, 900.0, 0.8)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert choice.n_heads == 2 and choice.n_plausible == 1  # the neighbour is 21.8 deg off the axis
    assert res.boxes[choice.index].tolist() == [130, 90, 190, 150]
    wide = choose_head(res, depth, FX, FY, CX, CY, TargetRule(max_off_axis_deg=30.0))
    assert wide.n_plausible == 2 and wide.index == choice.index
    assert not choice.ambiguous and choice.margin_deg > 10
    assert choice.depth_mm == pytest.approx(900.0)
    # the zoom window follows the chosen head
    assert res.head_box(index=choice.index).tolist() == [130, 90, 190, 150]
    assert res.head_box().tolist() == [10, 90, 70, 150]


def test_implausible_sizes_are_not_heads_and_no_head_gives_no_index():
    # a 20 px box at 900 mm is 60 mm wide: a head; a 240 px one at 2.5 m is 2 m wide: not a head
    res, depth = _scene([(0, 0, 160, 240, 2500.0, 0.9), (200, 110, 220, 130, 900.0, 0.5)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert choice.n_heads == 2 and choice.n_plausible == 1
    assert res.boxes[choice.index].tolist() == [200, 110, 220, 130]
    none, depth = _scene([(0, 0, 300, 240, 2500.0, 0.9)])
    assert choose_head(none, depth, FX, FY, CX, CY).index is None


def test_two_heads_about_as_central_are_flagged_and_indistinct_ones_fail():
    # mirror images about the centre, at the same depth: the costs tie -> cannot be told apart
    res, depth = _scene([(100, 90, 150, 150, 900.0, 0.9), (170, 90, 220, 150, 900.0, 0.8)])
    with pytest.raises(MeasurementError, match="cannot be told apart"):
        choose_head(res, depth, FX, FY, CX, CY)
    # the same pair, one 600 mm deeper: the nearer one wins, by 2.4 deg of depth cost -> ambiguous
    res, depth = _scene([(100, 90, 150, 150, 900.0, 0.9), (170, 90, 220, 150, 1500.0, 0.8)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert res.boxes[choice.index].tolist() == [100, 90, 150, 150]
    assert choice.ambiguous and choice.margin_deg == pytest.approx(2.4, abs=0.01)


def test_the_edge_nearest_the_target_in_3d_is_its_edge_not_the_best_scoring_neighbours():
    heads = [(130, 80, 190, 140, 900.0, 0.9),  # the target, on the axis
             (200, 100, 260, 160, 1400.0, 0.8)]  # a neighbour half a metre behind, to the right
    edges = [(180, 140, 250, 150, 1400.0, 0.95),  # the neighbour's rim, touching the target's disc box
             (130, 138, 190, 146, 930.0, 0.6)]  # the target's rim
    res, depth = _scene(heads, edges)
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert res.boxes[choice.index].tolist() == [130, 80, 190, 140]
    masks, info = select_target_instances(res, choice, depth)
    assert info["edge_rejected"] == 1
    assert res.boxes[info["edge"]].tolist() == [130, 138, 190, 146]
    assert masks[0].sum() == 60 * 60
    assert not np.array_equal(masks[1], res.masks[1])  # merge="best" would have taken the neighbour's
    # the neighbour's band alone (its disc unseen) is a head too, so its edge is still not the target's
    res2, depth2 = _scene(heads[:1], edges)
    choice2 = choose_head(res2, depth2, FX, FY, CX, CY)
    assert choice2.n_heads == 2
    assert res2.boxes[select_target_instances(res2, choice2, depth2)[1]["edge"]].tolist() == [130, 138, 190, 146]
    # a disc and its own band are one head
    res1, depth1 = _scene(heads[:1], edges[1:])
    choice1 = choose_head(res1, depth1, FX, FY, CX, CY)
    masks1, info1 = select_target_instances(res1, choice1, depth1)
    assert choice1.n_heads == 1 and info1["edge_rejected"] == 0 and masks1[1].sum() == 60 * 8


def test_a_capture_whose_only_heads_are_far_off_axis_fails_rather_than_measuring_a_neighbour():
    # the model missed the plant at the centre; the one head it saw is 21.8 deg off the optical axis
    res, depth = _scene([(10, 90, 70, 150, 900.0, 0.95)])
    with pytest.raises(MeasurementError, match="target head not in view.*nearest 21.8 deg"):
        choose_head(res, depth, FX, FY, CX, CY)
    assert choose_head(res, depth, FX, FY, CX, CY, TargetRule(max_off_axis_deg=25.0)).index == 0
    # a head of implausible size that far off is no reason to fail: no head at all
    big, depth = _scene([(0, 0, 60, 240, 2500.0, 0.9)])
    assert choose_head(big, depth, FX, FY, CX, CY).index is None


def test_rule_checks_its_settings():
    with pytest.raises(ValidationError, match="max_off_axis_deg"):
        TargetRule(max_off_axis_deg=0.0)
    with pytest.raises(ValidationError, match="min_width_mm"):
        TargetRule(min_width_mm=600.0)
    with pytest.raises(ValidationError, match="indistinct_deg"):
        TargetRule(indistinct_deg=5.0, ambiguous_deg=1.0)


def test_a_head_detected_twice_is_one_head_but_an_overlapping_neighbour_is_another():
    # a fragment inside the disc's box at its depth (a second detection of the same head): one head
    res, depth = _scene([(130, 90, 190, 150, 900.0, 0.9), (135, 95, 165, 125, 905.0, 0.4)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert choice.n_heads == 1 and not choice.ambiguous and choice.margin_deg == float("inf")
    # a neighbour overlapping the target in the image, 400 mm behind it and scoring higher
    res, depth = _scene([(100, 60, 160, 120, 1300.0, 0.9), (140, 90, 190, 150, 900.0, 0.7)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert choice.n_heads == 2 and res.boxes[choice.index].tolist() == [140, 90, 190, 150]


def test_two_pieces_of_one_band_are_one_head():
    # a side view's band in two pieces, left and right, 80 mm apart in depth, and no disc detection
    res, depth = _scene([], [(100, 100, 150, 130, 820.0, 0.6), (160, 100, 215, 130, 740.0, 0.5)])
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert choice.n_heads == 1 and choice.index == 0


def test_the_zoom_box_spans_the_targets_own_detections_not_a_neighbours():
    heads = [(130, 80, 190, 140, 900.0, 0.9),  # the target, on the axis
             (200, 90, 250, 150, 1400.0, 0.85)]  # a neighbour behind it, to the right
    edges = [(195, 130, 260, 160, 1400.0, 0.95),  # the neighbour's band, meeting the target's grown box
             (128, 138, 192, 150, 900.0, 0.3)]  # the target's own band, under its disc
    res, depth = _scene(heads, edges)
    choice = choose_head(res, depth, FX, FY, CX, CY)
    assert res.boxes[choice.index].tolist() == [130, 80, 190, 140]
    own = [res.boxes[i].tolist() for i in choice.members]
    assert own == [[130, 80, 190, 140], [128, 138, 192, 150]]
    assert choice.zoom_box(res).tolist() == [128, 80, 192, 150]
    # the box the zoom crop used to take joins the neighbour's better-scoring band
    assert res.head_box(index=choice.index).tolist() == [130, 80, 260, 160]
    none, depth = _scene([(0, 0, 300, 240, 2500.0, 0.9)])
    assert choose_head(none, depth, FX, FY, CX, CY).zoom_box(none) is None


def test_choose_target_looks_at_the_middle_only_when_the_whole_image_does_not_settle_it():
    from sunkit.seg.target import choose_target

    # the whole image sees only a neighbour 16.6 deg off the axis; the look finds the target on it
    res, res_depth = _scene([(30, 90, 110, 150, 900.0, 0.9)])
    look_res, look_depth = _scene([(135, 95, 185, 145, 900.0, 0.8)])
    depth = np.minimum(res_depth, look_depth)
    calls = []

    def look():
        calls.append(1)
        return look_res

    choice, pool = choose_target(res, depth, FX, FY, CX, CY, TargetRule(centre_look_deg=10), look)
    assert calls == [1] and len(pool.scores) == 2
    assert pool.boxes[choice.index].tolist() == [135, 95, 185, 145]
    # a target the whole image already shows near the axis: no look, the whole image's result
    near, depth = _scene([(135, 95, 185, 145, 900.0, 0.9)])
    choice, pool = choose_target(near, depth, FX, FY, CX, CY, TargetRule(centre_look_deg=10), look)
    assert calls == [1] and pool is near and choice.index == 0
    # centre_look_deg 0 (the default): every capture takes the look
    choice, pool = choose_target(near, depth, FX, FY, CX, CY, TargetRule(), look)
    assert calls == [1, 1] and len(pool.scores) == 2
    # no look given: the whole image alone
    choice, pool = choose_target(res, res_depth, FX, FY, CX, CY, TargetRule(), None)
    assert pool is res and choice.index == 0
    with pytest.raises(ValidationError, match="centre_look_deg"):
        TargetRule(centre_look_deg=-1)


def test_the_runner_up_is_the_head_the_choice_ranked_second():
    from sunkit.seg.target import choose_runner_up, choose_target

    # the nearer head wins by 2.4 deg of depth cost (ambiguous); its runner-up is the deeper one
    res, depth = _scene([(100, 90, 150, 150, 900.0, 0.9), (170, 90, 220, 150, 1500.0, 0.8)])
    first, pool = choose_target(res, depth, FX, FY, CX, CY)
    second, rest = choose_runner_up(res, depth, FX, FY, CX, CY)
    assert pool.boxes[first.index].tolist() == [100, 90, 150, 150]
    assert rest.boxes[second.index].tolist() == [170, 90, 220, 150] and len(rest.scores) == 1
    # two heads that cannot be told apart: the choice fails, and so does its runner-up
    tie, depth = _scene([(100, 90, 150, 150, 900.0, 0.9), (170, 90, 220, 150, 900.0, 0.8)])
    with pytest.raises(MeasurementError, match="cannot be told apart"):
        choose_runner_up(tie, depth, FX, FY, CX, CY)
    # one head only: no runner-up
    one, depth = _scene([(130, 90, 190, 150, 900.0, 0.9)])
    assert choose_runner_up(one, depth, FX, FY, CX, CY)[0].index is None


def test_a_close_call_measured_rather_than_failed_gives_both_heads():
    # what sunkit.batch.heads.model_masks does with close_call: the rule without its indistinct margin
    import dataclasses

    from sunkit.seg.target import INDISTINCT, choose_runner_up, choose_target

    tie, depth = _scene([(100, 90, 150, 150, 900.0, 0.9), (170, 90, 220, 150, 900.0, 0.8)])
    with pytest.raises(MeasurementError, match=INDISTINCT):
        choose_target(tie, depth, FX, FY, CX, CY)
    rule = dataclasses.replace(TargetRule(), indistinct_deg=0.0)
    first, pool = choose_target(tie, depth, FX, FY, CX, CY, rule)
    second, rest = choose_runner_up(tie, depth, FX, FY, CX, CY, rule)
    assert first.ambiguous and second.index is not None
    assert {tuple(pool.boxes[first.index].tolist()), tuple(rest.boxes[second.index].tolist())} == {
        (100, 90, 150, 150), (170, 90, 220, 150)}
