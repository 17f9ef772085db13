"""The cycle's state machine against a scripted station: every branch, no renderer needed."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from app.cycle import CleaningCycle, CornerTask, CycleFaultError, CycleSettings
from app.errors import DeviceError, NothingFoundError, SafetyError
from app.planning.toolpath import Toolpath
from calibration.camera import CameraModel
from calibration.se3 import make_transform

TASK = CornerTask(frame_id=0, corner_index=0, profile_height_m=0.08, profile_width_m=0.1)
WRIST = CameraModel(
    width=640,
    height=480,
    camera_matrix=[[900, 0, 319.5], [0, 900, 239.5], [0, 0, 1]],
    flange_from_camera=np.eye(4),
)


def strip_mask(length_px: int = 300) -> np.ndarray:
    mask = np.zeros((480, 640), np.uint8)
    mask[235:245, 170 : 170 + length_px] = 1
    return mask


@dataclass
class Detection:
    mask: np.ndarray
    score: float
    box: tuple[float, float, float, float] = (0, 0, 1, 1)


class ScriptedStation:
    """Looks return the scripted detections in turn; records every device call."""

    def __init__(self, looks: list[list[Detection]], confidence: float = 0.9, fail_on_path=False):
        self.looks = list(looks)
        self.calls: list[str] = []
        self.fail_on_path = fail_on_path
        self.refuse_path = False
        self.confidence = confidence
        image = np.zeros((480, 640, 3), np.uint8)
        self.fixed_camera = SimpleNamespace(
            capture=lambda: SimpleNamespace(image=image), model=None
        )
        self.wrist_camera = SimpleNamespace(
            capture_mean=lambda frames: SimpleNamespace(image=image), model=WRIST
        )
        self.tcp_from_flange = np.eye(4)
        self.segmenter = SimpleNamespace(predict=lambda img: self.looks.pop(0))
        station = self

        class Robot:
            def state(self):
                # camera 0.25 m above the top face looking down
                R = np.diag([1.0, -1.0, -1.0])
                return SimpleNamespace(
                    base_from_flange=make_transform(R, [0.45, 0.0, 0.33]), q=np.zeros(6)
                )

            kinematics = SimpleNamespace(ik_pose_nearest=lambda pose, q: np.zeros(6))

            def move_joints(self, q, speed, accel):
                station.calls.append("move_joints")

            def validate(self, toolpath):
                def refuse():
                    if station.refuse_path:
                        raise SafetyError("path rejected, nothing sent: waypoint 3: joint 6 speed")

                return SimpleNamespace(summary=lambda: "checked", raise_if_failed=refuse)

            def move_path(self, toolpath):
                station.calls.append("move_path")
                if station.fail_on_path:
                    raise DeviceError("protective stop at waypoint 5")

            def stop(self):
                station.calls.append("stop")

        class Tool:
            def enable(self):
                station.calls.append("tool_on")

            def disable(self):
                station.calls.append("tool_off")

        self.robot, self.tool = Robot(), Tool()

    def locator(self, image, camera, plane_z):
        if self.confidence < 0:
            raise NothingFoundError("no corner")
        return SimpleNamespace(
            corner_px=(10.0, 10.0),
            corner_base_m=(0.40, 0.0, plane_z),
            seam_direction_base=(1.0, 0.0),
            confidence=self.confidence,
        )

    def present(self, task):
        self.calls.append("present")

    def plan_cleaning(self, centerline, task):
        n = len(centerline)
        return Toolpath(
            poses=np.column_stack([centerline, np.tile([np.pi, 0, 0], (n, 1))]),
            speeds=0.03,
            accelerations=0.5,
            blend_radii=0.0,
            tool_on=True,
            pass_index=0,
        )

    def after_pass(self, task, toolpath):
        return toolpath.positions[toolpath.tool_on], np.nonzero(toolpath.tool_on)[0]

    def truth(self, task, executed):
        return {}


def run(station: ScriptedStation, **settings):
    return CleaningCycle(station, CycleSettings(**settings)).run_corner(TASK)


def test_no_seam_on_first_look_is_clean_without_cutting() -> None:
    station = ScriptedStation([[]])
    record = run(station)
    assert record.status == "clean" and record.passes == 0
    assert "move_path" not in station.calls and "tool_on" not in station.calls
    assert [t.phase for t in record.transitions] == ["locate", "approach", "inspect", "done"]


def test_seam_then_clean_takes_one_pass_with_tool_on_and_off() -> None:
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], []])
    record = run(station)
    assert record.status == "clean" and record.passes == 1
    i = station.calls.index("move_path")
    assert station.calls[i - 1] == "tool_on" and station.calls[i + 1] == "tool_off"


def test_pass_limit_flags_the_corner() -> None:
    looks = [[Detection(strip_mask(), 0.95)] for _ in range(4)]
    record = run(ScriptedStation(looks), max_passes=3)
    assert record.status == "flagged" and record.passes == 3
    assert "pass limit" in record.message


def test_low_scores_are_ignored_and_low_confidence_corner_is_flagged() -> None:
    record = run(ScriptedStation([[Detection(strip_mask(), 0.2)]]))
    assert record.status == "clean"
    record = run(ScriptedStation([[]], confidence=0.1))
    assert record.status == "flagged" and "confidence" in record.message
    record = run(ScriptedStation([[]], confidence=-1))
    assert record.status == "flagged" and "not found" in record.message


def test_a_seam_across_the_located_one_is_not_cut() -> None:
    mask = np.zeros((480, 640), np.uint8)
    mask[100:400, 315:325] = 1  # runs along image y: 90 degrees off the located seam
    station = ScriptedStation([[Detection(mask, 0.95)]])
    record = run(station)
    assert record.passes == 0 and "move_path" not in station.calls
    assert record.inspections[0]["off_seam_line"] == 1


def test_fault_during_path_stops_robot_and_tool_and_keeps_the_record() -> None:
    station = ScriptedStation([[Detection(strip_mask(), 0.95)]], fail_on_path=True)
    with pytest.raises(CycleFaultError) as info:
        run(station)
    record = info.value.record
    assert record.status == "failed" and "protective stop" in record.message
    tail = station.calls[station.calls.index("move_path") :]
    assert "stop" in tail and "tool_off" in tail
    assert record.transitions[-1].phase == "failed"


def test_leftover_specks_after_a_pass_get_a_residual_pass() -> None:
    speck = np.zeros((480, 640), np.uint8)
    speck[238:242, 300:304] = 1  # too small to be a seam, but flash all the same
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], [Detection(speck, 0.9)], []])
    record = run(station)
    assert record.status == "clean" and record.passes == 2
    assert record.inspections[1].get("residual") is True


def test_a_long_sliver_after_a_pass_is_cut_as_leftover_not_as_a_new_seam() -> None:
    sliver = np.zeros((480, 640), np.uint8)
    sliver[245:248, 170:470] = 1  # the seam's whole length, along one edge of the first cut
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], [Detection(sliver, 0.9)], []])
    record = run(station)
    assert record.status == "clean" and record.passes == 2
    assert record.inspections[1].get("residual") is True


def test_specks_on_the_first_look_are_flagged_not_cut() -> None:
    speck = np.zeros((480, 640), np.uint8)
    speck[238:242, 300:304] = 1
    station = ScriptedStation([[Detection(speck, 0.9)]])
    record = run(station)
    assert record.status == "flagged" and "move_path" not in station.calls


def test_a_detection_off_the_located_seam_line_is_not_cut() -> None:
    groove = np.zeros((480, 640), np.uint8)
    groove[100:110, 170:470] = 1  # parallel to the seam but ~28 mm beside it
    station = ScriptedStation([[Detection(groove, 0.99), Detection(strip_mask(), 0.6)], []])
    record = run(station)
    assert record.status == "clean" and record.passes == 1
    assert record.inspections[0]["off_seam_line"] == 1
    station = ScriptedStation([[Detection(groove, 0.99)]])
    record = run(station)
    assert record.passes == 0 and "off the seam line" in record.message
    assert "move_path" not in station.calls


def test_a_seam_just_beside_the_corridor_is_looked_at_again_from_above_it() -> None:
    # the located corner ~12 mm off across the seam: the whole seam beside the corridor
    beside = np.zeros((480, 640), np.uint8)
    beside[277:287, 170:470] = 1
    # (the scripted camera does not move: the second look shows the seam where the first did,
    # now on the corrected line)
    station = ScriptedStation([[Detection(beside, 0.95)], [Detection(beside, 0.95)], []])
    record = run(station)
    assert record.status == "clean" and record.passes == 1
    assert record.inspections[0]["off_seam_line"] == 1
    assert 0.010 < record.inspections[0]["reaimed_m"] < 0.013
    assert record.located["reaimed_from_wrist_m"] == record.inspections[0]["reaimed_m"]
    phases = [t.phase for t in record.transitions]
    assert phases[:5] == ["locate", "approach", "inspect", "approach", "inspect"]
    # once only: a second look that shows it beside the corrected line is not followed
    farther = np.zeros((480, 640), np.uint8)
    farther[319:329, 170:470] = 1
    station = ScriptedStation([[Detection(beside, 0.95)], [Detection(farther, 0.95)]])
    record = run(station)
    assert record.passes == 0 and "move_path" not in station.calls
    assert "reaimed_m" not in record.inspections[1]
    # a short piece beside the line is no reason to move
    short = np.zeros((480, 640), np.uint8)
    short[277:287, 170:230] = 1
    station = ScriptedStation([[Detection(short, 0.95)]])
    record = run(station)
    assert record.passes == 0 and len(record.inspections) == 1


def test_a_path_that_fails_validation_flags_the_corner_and_sends_nothing() -> None:
    station = ScriptedStation([[Detection(strip_mask(), 0.95)]])
    station.refuse_path = True
    record = run(station)  # no CycleFaultError: the station is fine, the next corner runs
    assert record.status == "flagged" and "nothing sent" in record.message
    assert "move_path" not in station.calls and "tool_on" not in station.calls


def _speck(rng, s: tuple[float, float], n: tuple[float, float], count: int = 50) -> np.ndarray:
    return np.column_stack([rng.uniform(*s, count), rng.uniform(*n, count), np.full(count, 0.08)])


def _reach(cuts: list[np.ndarray], points: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest cut (polylines densified to 0.1 mm)."""
    from app.planning.curve import point_to_polyline

    return np.min([point_to_polyline(points, cut) for cut in cuts], axis=0)


def test_residual_cuts_visit_specks_on_both_sides_in_order() -> None:
    from app.cycle import residual_cuts

    rng = np.random.default_rng(0)
    left = _speck(rng, (0.010, 0.013), (0.0015, 0.0025))
    right = _speck(rng, (0.030, 0.032), (-0.0025, -0.0015))
    cuts = residual_cuts(np.vstack([right, left]), np.array([1.0, 0.0]), 0.004)
    assert len(cuts) == 1  # one after the other along the seam: one cut
    assert np.all(np.diff(cuts[0][:, 0]) >= -1e-12)  # monotone along the seam
    assert _reach(cuts, left).max() < 0.001 and _reach(cuts, right).max() < 0.001


def test_residual_cuts_reach_the_whole_of_specks_side_by_side() -> None:
    """Specks on both sides of the seam at the same place (flash wider than the tool on both
    edges) are each cut over their whole length: one line along the seam reaches neither."""
    from app.cycle import residual_cuts

    rng = np.random.default_rng(1)
    above = _speck(rng, (0.030, 0.038), (0.0035, 0.0042))
    below = _speck(rng, (0.032, 0.040), (-0.0042, -0.0035))
    later = _speck(rng, (0.060, 0.062), (0.0035, 0.0040))
    cuts = residual_cuts(np.vstack([above, below, later]), np.array([1.0, 0.0]), 0.008)
    assert len(cuts) == 2
    for cut in cuts:
        assert np.all(np.diff(cut[:, 0]) >= -1e-12)
    # every leftover point within 1 mm of a cut: well inside the 3.5 mm tool radius
    assert _reach(cuts, np.vstack([above, below, later])).max() < 0.001


def test_residual_cuts_split_a_leftover_wider_than_a_cut_into_lanes() -> None:
    """The two edges of a bulge the first pass left, joined past the corner's tip: one speck
    11 mm across the seam. A cut through its middle would pass over the cleaned centre and
    reach neither edge (the cutter's radius is 3.5 mm)."""
    from app.cycle import residual_cuts

    rng = np.random.default_rng(2)
    upper = _speck(rng, (0.000, 0.006), (0.0035, 0.0056), 200)
    lower = _speck(rng, (0.000, 0.006), (-0.0056, -0.0035), 200)
    tip = _speck(rng, (0.0055, 0.0065), (-0.0056, 0.0056), 200)
    leftover = np.vstack([upper, lower, tip])
    cuts = residual_cuts(leftover, np.array([1.0, 0.0]), 0.008, lane_m=0.004)
    assert len(cuts) >= 3
    assert _reach(cuts, leftover).max() < 0.0025  # every point well inside one cut's reach


def test_a_short_piece_after_a_pass_is_cut_as_a_leftover_along_the_seam() -> None:
    piece = np.zeros((480, 640), np.uint8)
    piece[222:258, 300:312] = 1  # 3 mm along, 10 mm across: a bulge the pass left, not a seam
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], [Detection(piece, 0.9)], []])
    planned = []
    plan = station.plan_cleaning
    station.plan_cleaning = lambda cut, task: planned.append(cut) or plan(cut, task)
    record = run(station)
    assert record.status == "clean" and record.passes == 2
    assert record.inspections[1].get("residual") is True
    # the leftover's cuts run along the located seam (base x), not across it
    for cut in planned[1:]:
        chord = cut[-1, :2] - cut[0, :2]
        assert abs(chord[1]) < 1e-9 < abs(chord[0])


def test_join_toolpaths_runs_each_cut_with_the_tool_off_between() -> None:
    from app.cycle import join_toolpaths
    from app.planning.planner import plan

    a = np.column_stack([np.linspace(0.40, 0.41, 6), np.full(6, 0.004), np.full(6, 0.08)])
    b = a + np.array([0.0, -0.008, 0.0])
    parts = [plan(p, (0.0, 0.0, 1.0)) for p in (a, b)]
    joined = join_toolpaths(parts)
    assert len(joined) == len(parts[0]) + len(parts[1])
    assert set(joined.pass_index[joined.tool_on]) == {0, 1}
    # between the cuts the tool is off and the move is above the top face
    gap = slice(len(parts[0]) - 1, len(parts[0]) + 1)
    assert not np.any(joined.tool_on[gap]) and np.all(joined.positions[gap, 2] > 0.09)


def test_a_path_the_planner_refuses_flags_the_corner() -> None:
    from app.errors import InputError

    station = ScriptedStation([[Detection(strip_mask(), 0.95)]])

    def refuse(centerline, task):
        raise InputError("points: expected a path that does not cross itself, got one that does")

    station.plan_cleaning = refuse
    record = run(station)
    assert record.status == "flagged" and "cross itself" in record.message
    assert "tool_on" not in station.calls


@pytest.mark.parametrize(("width", "higher"), [(0.06, False), (0.12, True)])
def test_the_wrist_view_holds_the_whole_miter_and_its_margins(width, higher) -> None:
    """A 120 mm profile's miter (170 mm) and the fin past its outer corner do not fit the
    wrist image from 0.25 m (178 mm across): the camera looks from higher up instead of
    leaving the seam's end outside the image, uncut."""
    from calibration.se3 import invert, pose_to_matrix, transform_points

    station = ScriptedStation([])
    cycle = CleaningCycle(station, CycleSettings(view_height_m=0.25))
    task = CornerTask(0, 0, profile_height_m=0.08, profile_width_m=width)
    corner, d = np.array([0.40, 0.0, 0.08]), np.array([np.cos(0.3), np.sin(0.3)])
    pose, height = cycle._view_pose(task, corner, d)
    base_from_camera = pose_to_matrix(pose)  # flange = camera = TCP in the scripted station
    assert (height > 0.25) is higher and height == pytest.approx(base_from_camera[2, 3] - 0.08)
    miter = width * np.sqrt(2.0)
    ends = np.array([[*(corner[:2] + d * s), 0.08] for s in (-0.007, miter + 0.007)])
    px = WRIST.project(transform_points(invert(base_from_camera), ends))
    assert np.all(px >= 0) and np.all(px <= [639, 479])


def _with_look_along(station: ScriptedStation, pieces: list[list[Detection]]) -> list:
    calls: list = []

    def along_line(image, start, end):
        calls.append((np.asarray(start), np.asarray(end)))
        return pieces.pop(0)

    station.segmenter.along_line = along_line
    return calls


def test_a_sliver_only_the_look_along_the_line_sees_gets_a_leftover_pass() -> None:
    sliver = np.zeros((480, 640), np.uint8)
    sliver[236:238, 400:420] = 1
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], [], []])
    calls = _with_look_along(station, [[Detection(sliver, 0.9)], []])
    record = run(station, min_leftover_score=0.8)
    assert record.status == "clean" and record.passes == 2
    assert record.inspections[1]["leftovers_along_line"] == [{"score": 0.9, "area_px": 40}]
    assert record.inspections[1].get("residual") is True
    assert len(calls) == 2  # after each pass, never on the first look
    start, end = calls[0]
    # the located seam runs along the image's x axis through the middle row (see Robot.state)
    assert abs(start[1] - 239.5) < 2 and abs(end[1] - 239.5) < 2 and end[0] - start[0] > 300


@pytest.mark.parametrize("gate", [None, 0.95])
def test_the_look_along_the_line_is_gated(gate: float | None) -> None:
    sliver = np.zeros((480, 640), np.uint8)
    sliver[236:238, 400:420] = 1
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], []])
    calls = _with_look_along(station, [[Detection(sliver, 0.9)]])
    record = run(station, min_leftover_score=gate)
    assert record.status == "clean" and record.passes == 1
    assert len(calls) == (0 if gate is None else 1)


def test_flash_wider_than_a_cut_gets_side_cuts_in_the_same_pass() -> None:
    wide = np.zeros((480, 640), np.uint8)
    wide[225:255, 170:470] = 1  # 30 px = 8.3 mm across: wider than one 4 mm lane
    station = ScriptedStation([[Detection(wide, 0.95)], []])
    record = run(station, min_side_flash_m2=3e-7)
    assert record.status == "clean" and record.passes == 1
    assert record.inspections[0]["side_cuts"] >= 2  # one on each side
    plain = ScriptedStation([[Detection(wide, 0.95)], []])
    assert "side_cuts" not in run(plain).inspections[0]  # off unless configured
    narrow = ScriptedStation([[Detection(strip_mask(), 0.95)], []])  # 2.8 mm: one cut clears it
    assert "side_cuts" not in run(narrow, min_side_flash_m2=3e-7).inspections[0]


def test_executed_points_split_into_the_seam_cut_and_the_cuts_beside_it() -> None:
    seam = np.column_stack([np.linspace(0, 0.1, 51), np.zeros(51), np.zeros(51)])
    side = seam[:20] + np.array([0.0, 0.0005, 0.0])  # starts right beside the seam cut's start
    executed = np.concatenate([seam, side[::-1]])
    # the seam cut's toolpath has 55 waypoints (approach and retreat included), the side cut's 24
    waypoints = np.concatenate([np.arange(2, 53), 55 + np.arange(2, 22)])
    ctx = {"seam_waypoints": 55}
    passes = CleaningCycle._executed_passes(executed, waypoints, ctx)
    assert [p.kind for p in passes] == ["seam", "residual"]
    assert np.array_equal(passes[0].points, seam) and len(passes[1].points) == 20
    only = CleaningCycle._executed_passes(seam, np.arange(51), {"seam_waypoints": 51})
    assert [p.kind for p in only] == ["seam"]
    leftover = CleaningCycle._executed_passes(
        seam, np.arange(51), {"seam_waypoints": 55, "residual": True}
    )
    assert [p.kind for p in leftover] == ["residual"]


class _Looks:
    """A reporter that keeps which looks got an overlay."""

    def __init__(self) -> None:
        self.looks: list[int] = []

    def fixed_overlay(self, record, image, result):
        return None

    def wrist_overlay(self, record, image, detection, lines_px, pass_no):
        self.looks.append(pass_no)
        return f"overlays/wrist{pass_no}.png"


def test_the_look_that_hits_the_pass_limit_is_in_the_report() -> None:
    looks = [[Detection(strip_mask(), 0.95)] for _ in range(4)]
    reporter = _Looks()
    cycle = CleaningCycle(ScriptedStation(looks), CycleSettings(max_passes=3), reporter=reporter)
    record = cycle.run_corner(TASK)
    assert record.status == "flagged" and reporter.looks == [0, 1, 2, 3]
    assert record.images[-1] == "overlays/wrist3.png"


def test_a_detection_on_the_band_already_cut_is_not_cut_again() -> None:
    """The second look sees the same strip where the tool has just passed (a foiled
    profile's white core): with swept_half_width_m the corner is done after one pass;
    without it, it is cut again."""
    looks = [[Detection(strip_mask(), 0.95)], [Detection(strip_mask(), 0.9)], []]
    record = run(ScriptedStation(looks), swept_half_width_m=0.002)
    assert record.status == "clean" and record.passes == 1
    assert "already cut" in record.message
    assert record.inspections[1]["on_swept_band"][0]["area_px"] == 3000
    looks = [[Detection(strip_mask(), 0.95)], [Detection(strip_mask(), 0.9)], []]
    assert run(ScriptedStation(looks)).passes == 2


def test_flash_beside_the_band_already_cut_is_still_cut() -> None:
    """Leftover 10 px (2.8 mm at this view) beside the first cut lies off its band."""
    beside = np.zeros((480, 640), np.uint8)
    beside[247:252, 200:400] = 1
    looks = [[Detection(strip_mask(), 0.95)], [Detection(beside, 0.9)], []]
    record = run(ScriptedStation(looks), swept_half_width_m=0.002)
    assert record.passes == 2 and "on_swept_band" not in record.inspections[1]


def test_swept_points_follow_only_the_cutting_moves() -> None:
    from app.cycle import swept_points

    pos = np.array([[0, 0, 0.1], [0, 0, 0.08], [0.01, 0, 0.08], [0.01, 0, 0.1], [0.05, 0, 0.1]])
    tp = Toolpath(
        poses=np.column_stack([pos, np.tile([np.pi, 0, 0], (5, 1))]),
        speeds=0.03,
        accelerations=0.5,
        blend_radii=0.0,
        tool_on=np.array([False, False, True, False, False]),
        pass_index=0,
    )
    pts = swept_points(tp, step_m=0.001)
    assert pts.shape[1] == 2 and len(pts) == 10  # the waypoint and 9 between
    assert pts[:, 0].min() >= 0.0 and pts[:, 0].max() <= 0.01 + 1e-12


def test_a_simulator_reports_the_flash_left_after_each_pass() -> None:
    station = ScriptedStation([[Detection(strip_mask(), 0.95)], [Detection(strip_mask(), 0.9)], []])
    left = iter([1.5, 0.0, 0.0])
    station.truth = lambda task, executed: {"residual_flash_mm2": next(left)}
    record = run(station)
    assert [i.get("sim_flash_left_mm2") for i in record.inspections] == [1.5, 0.0, None]
    assert "sim_flash_left_mm2" not in run(ScriptedStation([[]])).inspections[0]


def test_the_first_look_segments_the_mean_of_its_frames_later_looks_one() -> None:
    from app.cameras.camera import Frame

    st = ScriptedStation([[Detection(strip_mask(), 0.9)], []])
    looks: list[int] = []

    def frame(level: int) -> Frame:
        return Frame(np.full((480, 640, 3), level, np.uint8), 0.0, "wrist")

    st.wrist_camera.capture_mean = lambda n: (looks.append(n), frame(30 if n > 1 else 200))[1]
    seen: list[int] = []
    predict = st.segmenter.predict
    st.segmenter.predict = lambda img: (seen.append(int(img[0, 0, 0])), predict(img))[1]
    record = run(st, seam_look_frames=3)
    assert record.status == "clean"
    assert looks == [3, 1] and seen == [30, 200]
