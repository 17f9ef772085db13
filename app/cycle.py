"""The cleaning cycle as an explicit state machine, one corner at a time.

    LOCATE ──> APPROACH ──> INSPECT ──(no seam)──────────────> DONE (clean)
                              │  ▲
                      (seam)  ▼  │ (look again)
                             PLAN ──> CLEAN
    any phase ──(low confidence / implausible seam / pass limit)──> FLAGGED
    any phase ──(fault)──> FAILED: motion stopped, tool off, run record kept

Every transition is recorded with its time. A fault stops the whole run (a person must look);
the run record on disk lets ``seampath run`` resume without redoing finished corners.
"""

from __future__ import annotations

import contextlib
import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from app.errors import DeviceError, InputError, NothingFoundError, SafetyError
from calibration.camera import back_project_to_plane
from calibration.se3 import invert, look_at, matrix_to_pose, transform_points


class Phase(enum.StrEnum):
    LOCATE = "locate"
    APPROACH = "approach"
    INSPECT = "inspect"
    PLAN = "plan"
    CLEAN = "clean"
    DONE = "done"
    FLAGGED = "flagged"
    FAILED = "failed"


@dataclass(frozen=True)
class CornerTask:
    """One corner to clean. ``profile_height_m`` comes with the order (the profile type): the
    top face the vision back-projects onto."""

    frame_id: int
    corner_index: int
    profile_height_m: float
    profile_width_m: float

    @property
    def key(self) -> str:
        return f"frame{self.frame_id:03d}_corner{self.corner_index}"


@dataclass(frozen=True)
class CycleSettings:
    max_passes: int = 3
    min_locate_confidence: float = 0.3
    min_seam_score: float = 0.5
    view_height_m: float = 0.22  # wrist camera above the top face while inspecting
    seam_look_frames: int = 1  # frames averaged on the first look (the seam's); later looks: one
    # The view must hold the miter and this much past each end (the fin squeezed out past
    # the outer corner is up to 4 mm, the located corner ~1-2 mm off): a longer miter (wide
    # profiles) is looked at from higher up rather than cut off by the image border.
    view_margin_m: float = 0.007
    view_border_px: float = 8.0
    max_direction_error_rad: float = 0.35  # seam from the wrist vs. from the fixed camera
    max_seam_length: float = 1.6  # x the miter length (width * sqrt 2)
    min_residual_pass_m: float = 0.008  # shortest pass over leftover flash
    seam_corridor_m: float = 0.008  # detections must lie this close to the located seam line
    # A first look whose only seam lies beside that corridor, parallel to the located seam
    # (within ``reaim_angle_rad``), at most this far off it and as long as half the miter,
    # shows where the seam runs better than the fixed camera did (it is the close-up): the
    # wrist camera is moved above it and looks again, once. None: not done.
    reaim_max_m: float | None = 0.016
    reaim_angle_rad: float = 0.1
    residual_lane_m: float = 0.004  # leftovers wider across the seam get one cut per lane
    # After a pass, the segmenter also looks along the located seam line itself (its
    # ``along_line``, where it has one) and pieces scoring at least this count as flash left:
    # slivers a pass leaves are too short for the whole-seam detector. None: not done.
    min_leftover_score: float | None = None
    # On a look that finds the seam, flash farther than half a lane from its centerline (a
    # seam wider than one cut clears, a bulge) gets cuts beside the seam cut in the same pass,
    # when there is at least this much of it (m^2). None: not done.
    min_side_flash_m2: float | None = None
    # After a pass, a detection lying (ON_BAND_SHARE of its pixels) within this distance of
    # where the tool already cut is the cut's own trace (a foiled profile shows its white
    # core there), not flash: the cut took all flash within its radius, and the same cut
    # again would take nothing, so it is not cut. The tool's radius. None: not done.
    swept_half_width_m: float | None = None
    approach_joint_speed: float = 1.0  # rad/s
    approach_joint_accel: float = 1.4  # rad/s^2


def _on_plane(
    mask: Any,
    camera: Any,
    base_from_camera: NDArray[np.float64],
    task: CornerTask,
    corner: NDArray[np.float64],
    max_points: int,
) -> NDArray[np.float64]:
    """A mask's pixels (every k-th, at most about ``max_points``) on the profile's top face,
    base-frame xy relative to the located corner (m)."""
    pixels = np.argwhere(np.asarray(mask) > 0)[:, ::-1].astype(np.float64)
    if len(pixels) > max_points:
        pixels = pixels[:: len(pixels) // max_points]
    if len(pixels) == 0:
        return np.zeros((0, 2))
    rel = back_project_to_plane(camera, pixels, base_from_camera, task.profile_height_m)
    out: NDArray[np.float64] = rel[:, :2] - corner[:2]
    return out


# The share of a detection's pixels within the band already cut that makes it the cut's own
# trace. Measured on the sim demo (seed 7, stage-5 model): the 8 detections after a pass were
# all on cleaned corners (the cut had taken every flash cell); within the tool's radius
# (3.5 mm) of the cut lay 94-100 % of their pixels (within 3 mm: 85-97 %). With a 2 mm tool
# (10 frames), which leaves real slivers, the corners left with flash were the same 6 of 40
# with and without the rule; 3 corners kept 0.04-0.25 mm^2 more, and the 3 corners flagged
# at the pass limit on a cleaned surface were not.
ON_BAND_SHARE = 0.9


@dataclass(frozen=True)
class SeamMask:
    """The seam as the cycle cuts it: the union of the detections on the seam line."""

    mask: NDArray[np.bool_]
    score: float
    box: tuple[float, float, float, float]
    detections: int


@dataclass(frozen=True)
class ExecutedPass:
    """Tool-tip points (N, 3, base frame) of one pass. ``kind``: "seam" follows a seam's
    centerline; "residual" goes over leftover flash and need not follow the seam."""

    kind: str
    points: NDArray[np.float64]


@dataclass
class Transition:
    t_s: float
    phase: str
    note: str = ""


@dataclass
class CornerRecord:
    task: CornerTask
    status: str = "pending"  # clean | flagged | failed
    clean: bool = False
    passes: int = 0
    message: str = ""
    located: dict[str, Any] | None = None
    inspections: list[dict[str, Any]] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    truth: dict[str, Any] = field(default_factory=dict)
    images: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.task.key,
            "frame_id": self.task.frame_id,
            "corner_index": self.task.corner_index,
            "status": self.status,
            "clean": self.clean,
            "passes": self.passes,
            "message": self.message,
            "located": self.located,
            "inspections": self.inspections,
            "transitions": [t.__dict__ for t in self.transitions],
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
            "images": self.images,
            **self.truth,
        }


class Locator(Protocol):
    def __call__(self, image: NDArray[np.uint8], camera: Any, plane_z: float) -> Any: ...


class Station(Protocol):
    """What the cycle needs from a station (sim or real)."""

    fixed_camera: Any
    wrist_camera: Any
    robot: Any
    tool: Any
    segmenter: Any
    locator: Locator
    tcp_from_flange: NDArray[np.float64]

    def present(self, task: CornerTask) -> None: ...

    def plan_cleaning(self, centerline_base: NDArray[np.float64], task: CornerTask) -> Any: ...

    def after_pass(
        self, task: CornerTask, toolpath: Any
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Called after each cleaning pass; returns the tool-tip points that cut (N, 3, base
        frame) and, for each, the toolpath waypoint it was running to (N,)."""
        ...

    def truth(self, task: CornerTask, executed: list[ExecutedPass]) -> dict[str, Any]: ...


class Reporter(Protocol):
    def fixed_overlay(self, record: CornerRecord, image: Any, result: Any) -> str | None: ...

    def wrist_overlay(
        self, record: CornerRecord, image: Any, detection: Any, lines_px: Any, pass_no: int
    ) -> str | None: ...


def residual_cuts(
    points_base: NDArray[np.float64],
    direction: NDArray[np.float64],
    min_length_m: float,
    lane_m: float = 0.004,
) -> list[NDArray[np.float64]]:
    """Cuts along the seam direction over leftover flash points (N, 3, base frame), one pass.

    The points are grouped into specks (gaps over 1.5 mm split them); a speck wider across
    the seam than ``lane_m`` (what one cut clears with a margin: the cutter's diameter less
    its placement error) is split into lanes across the seam, so the two edges of a bulge
    the first pass left are not aimed at through their empty middle. Each speck or lane gets a
    stretch through its centre line along the seam, at least ``min_length_m`` long. The
    stretches go into as few cuts as possible, each running forward along the seam with no
    two of its stretches side by side (greedy interval partitioning), so that specks on both
    sides of the seam at the same place are each cut over their whole length: a single line
    cannot pass through both. Returns the cuts as polylines (M, 3)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    d = np.array([direction[0], direction[1], 0.0]) / np.linalg.norm(direction)
    across_axis = np.array([-d[1], d[0], 0.0])
    pairs = cKDTree(points_base[:, :2]).query_pairs(0.0015, output_type="ndarray")
    n = len(points_base)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    pieces = []
    for k in np.unique(labels):
        speck = points_base[labels == k]
        across = speck @ across_axis
        lanes = max(1, int(np.ceil((across.max() - across.min()) / lane_m - 1e-9)))
        edges = np.linspace(across.min(), across.max(), lanes + 1)
        lane = np.clip(np.searchsorted(edges, across, side="right") - 1, 0, lanes - 1)
        pieces += [speck[lane == j] for j in range(lanes) if np.any(lane == j)]
    stretches = []
    for piece in pieces:
        centre = piece.mean(axis=0)
        s = piece @ d
        lo, hi = float(s.min()), float(s.max())
        if hi - lo < min_length_m:
            mid = (lo + hi) / 2
            lo, hi = mid - min_length_m / 2, mid + min_length_m / 2
        stretches.append((lo, hi, centre - (centre @ d) * d))
    stretches.sort(key=lambda item: item[0])
    chains: list[list[tuple[float, float, NDArray[np.float64]]]] = []
    for stretch in stretches:
        # the first cut this stretch can follow on, without overlapping its last stretch
        for chain in chains:
            if chain[-1][1] <= stretch[0]:
                chain.append(stretch)
                break
        else:
            chains.append([stretch])
    cuts = []
    for chain in chains:
        line = []
        for lo, hi, offset in chain:
            t = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / 0.001)) + 1))
            line.append(offset + t[:, None] * d)
        cuts.append(np.concatenate(line))
    return cuts


def swept_points(toolpath: Any, step_m: float = 0.0005) -> NDArray[np.float64]:
    """Points (N, 2, base frame) every ``step_m`` along the toolpath's cutting moves (those
    into a waypoint with the tool on), where the tool has passed."""
    pos = np.asarray(toolpath.positions, dtype=np.float64)[:, :2]
    on = np.asarray(toolpath.tool_on, dtype=bool)
    out = [pos[on]]
    for i in np.flatnonzero(on[1:]) + 1:
        a, b = pos[i - 1], pos[i]
        k = int(np.ceil(np.linalg.norm(b - a) / step_m))
        if k > 1:
            t = np.arange(1, k)[:, None] / k
            out.append(a + t * (b - a))
    return np.concatenate(out)


def swept_share(
    mask: Any,
    camera: Any,
    base_from_camera: NDArray[np.float64],
    task: CornerTask,
    swept: Any,
    half_width_m: float,
) -> float:
    """The share of a detection's pixels (on the plane of the profile top) that lie within
    ``half_width_m`` of where the tool has passed (``swept``: a scipy cKDTree of
    ``swept_points``)."""
    pixels = np.argwhere(np.asarray(mask) > 0)[:, ::-1].astype(np.float64)
    if len(pixels) == 0 or swept.n == 0:
        return 0.0
    if len(pixels) > 2000:
        pixels = pixels[:: len(pixels) // 2000]
    on_plane = back_project_to_plane(camera, pixels, base_from_camera, task.profile_height_m)
    dist, _ = swept.query(on_plane[:, :2], distance_upper_bound=half_width_m)
    return float(np.mean(np.isfinite(dist)))


def join_toolpaths(toolpaths: list[Any]) -> Any:
    """One toolpath running several planned cuts in turn (each with its own approach and
    retreat, the tool on only in the cuts); pass indices stay distinct per cut."""
    from app.planning.toolpath import Toolpath

    if len(toolpaths) == 1:
        return toolpaths[0]
    index, offset = [], 0
    for tp in toolpaths:
        index.append(np.where(tp.pass_index >= 0, tp.pass_index + offset, -1))
        offset += int(tp.pass_index.max()) + 1
    return Toolpath(
        poses=np.concatenate([tp.poses for tp in toolpaths]),
        speeds=np.concatenate([tp.speeds for tp in toolpaths]),
        accelerations=np.concatenate([tp.accelerations for tp in toolpaths]),
        blend_radii=np.concatenate([tp.blend_radii for tp in toolpaths]),
        tool_on=np.concatenate([tp.tool_on for tp in toolpaths]),
        pass_index=np.concatenate(index),
        metadata={"cuts": [tp.metadata for tp in toolpaths]},
    )


class CycleFaultError(Exception):
    """A fault that stopped the run; ``record`` says what happened up to the fault."""

    def __init__(self, message: str, record: CornerRecord) -> None:
        super().__init__(message)
        self.record = record


class CleaningCycle:
    def __init__(
        self,
        station: Station,
        settings: CycleSettings,
        reporter: Reporter | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.station = station
        self.settings = settings
        self.reporter = reporter
        self.clock = clock

    # ------------------------------------------------------------------ state machine
    def run_corner(self, task: CornerTask) -> CornerRecord:
        record = CornerRecord(task)
        start = self.clock()
        executed: list[ExecutedPass] = []
        phase = Phase.LOCATE
        context: dict[str, Any] = {}
        try:
            self.station.present(task)
            while phase not in (Phase.DONE, Phase.FLAGGED, Phase.FAILED):
                record.transitions.append(Transition(self.clock() - start, phase.value))
                t0 = self.clock()
                phase = self._step(phase, task, record, context, executed)
                key = record.transitions[-1].phase
                record.timings_s[key] = record.timings_s.get(key, 0.0) + self.clock() - t0
        except (SafetyError, InputError) as exc:
            # Validation refused a command before anything was sent, or what the cameras gave
            # makes no valid path: this corner needs a person, the station itself is fine, so
            # the run goes on with the next corner.
            self._safe_stop()
            phase = Phase.FLAGGED
            record.message = f"not cut: {exc}"
        except DeviceError as exc:
            self._safe_stop()
            record.status = "failed"
            record.message = f"{type(exc).__name__}: {exc}"
            record.transitions.append(
                Transition(self.clock() - start, Phase.FAILED.value, record.message)
            )
            record.timings_s["total"] = self.clock() - start
            record.truth = self.station.truth(task, executed)
            raise CycleFaultError(record.message, record) from exc
        record.transitions.append(Transition(self.clock() - start, phase.value, record.message))
        if phase is Phase.DONE:
            record.status = "clean"
        elif phase is Phase.FLAGGED:
            record.status = "flagged"
        record.timings_s["total"] = self.clock() - start
        record.truth = self.station.truth(task, executed)
        if "clean" in record.truth:  # the simulator knows the real answer
            record.clean = bool(record.truth["clean"])
        return record

    def _step(
        self,
        phase: Phase,
        task: CornerTask,
        record: CornerRecord,
        ctx: dict[str, Any],
        executed: list[ExecutedPass],
    ) -> Phase:
        if phase is Phase.LOCATE:
            return self._locate(task, record, ctx)
        if phase is Phase.APPROACH:
            self._move_to_view(ctx["view_tcp_pose"])
            return Phase.INSPECT
        if phase is Phase.INSPECT:
            return self._inspect(task, record, ctx)
        if phase is Phase.PLAN:
            planned = [self.station.plan_cleaning(cut, task) for cut in ctx["cuts_base"]]
            ctx["seam_waypoints"] = len(planned[0])  # the seam cut runs first
            toolpath = join_toolpaths(planned)
            # Validate before the tool spins up; move_path validates again before sending.
            report = self.station.robot.validate(toolpath)
            record.inspections[-1]["toolpath_waypoints"] = len(toolpath)
            record.inspections[-1]["validation"] = report.summary()
            report.raise_if_failed()
            ctx["toolpath"] = toolpath
            return Phase.CLEAN
        if phase is Phase.CLEAN:
            self._clean(ctx["toolpath"])
            record.passes += 1
            ctx.setdefault("swept_xy", []).append(swept_points(ctx["toolpath"]))
            points, waypoints = self.station.after_pass(task, ctx["toolpath"])
            executed.extend(self._executed_passes(points, waypoints, ctx))
            # what only a simulator knows, pass by pass: the flash this pass left (a later
            # look that still sees a seam where none is left is the model's doing)
            left = self.station.truth(task, executed).get("residual_flash_mm2")
            if left is not None:
                record.inspections[-1]["sim_flash_left_mm2"] = left
            self._move_to_view(ctx["view_tcp_pose"])
            return Phase.INSPECT
        raise AssertionError(f"no step for {phase}")

    # ------------------------------------------------------------------ phases
    def _locate(self, task: CornerTask, record: CornerRecord, ctx: dict[str, Any]) -> Phase:
        frame = self.station.fixed_camera.capture()
        try:
            result = self.station.locator(
                frame.image, self.station.fixed_camera.model, task.profile_height_m
            )
        except NothingFoundError as exc:
            record.message = f"corner not found by the fixed camera: {exc}"
            if self.reporter:
                name = self.reporter.fixed_overlay(record, frame.image, None)
                if name:
                    record.images.append(name)
            return Phase.FLAGGED
        corner = np.asarray(result.corner_base_m, dtype=np.float64)
        direction = np.asarray(result.seam_direction_base, dtype=np.float64)
        record.located = {
            "corner_px": list(map(float, result.corner_px)),
            "corner_base_m": corner.tolist(),
            "seam_direction_base": direction.tolist(),
            "confidence": float(result.confidence),
        }
        if self.reporter:
            name = self.reporter.fixed_overlay(record, frame.image, result)
            if name:
                record.images.append(name)
        if result.confidence < self.settings.min_locate_confidence:
            record.message = f"corner confidence {result.confidence:.2f} below the gate"
            return Phase.FLAGGED
        ctx["corner"] = corner
        ctx["direction"] = direction / np.linalg.norm(direction)
        ctx["view_tcp_pose"], height = self._view_pose(task, corner, ctx["direction"])
        record.located["view_height_m"] = round(height, 4)
        return Phase.APPROACH

    def _view_pose(
        self, task: CornerTask, corner: NDArray[np.float64], direction: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], float]:
        """TCP pose that puts the wrist camera straight above the middle of the miter, with the
        seam running along the image's x axis, ``view_height_m`` above the top face or higher
        where the miter and its margins would not fit in the image; and that height (m)."""
        camera = self.station.wrist_camera.model
        miter = task.profile_width_m * np.sqrt(2.0)
        z = task.profile_height_m
        target = np.array([*(corner[:2] + direction * miter / 2.0), z])
        ends = self._miter_ends(task, corner, direction)
        up = np.array([-direction[1], direction[0], 0.0])  # image "up" perpendicular to the seam
        border = self.settings.view_border_px
        height = self.settings.view_height_m
        for _ in range(40):  # 5 % higher each step: up to 7x the set height
            base_from_camera = look_at(target + np.array([0.0, 0.0, height]), target, up=up)
            px = camera.project(transform_points(invert(base_from_camera), ends))
            inside = (px >= border) & (px <= np.array([camera.width, camera.height]) - 1 - border)
            if np.all(inside):
                break
            height *= 1.05
        flange_from_camera = camera.flange_from_camera
        base_from_flange = base_from_camera @ invert(flange_from_camera)
        pose = matrix_to_pose(base_from_flange @ invert(self.station.tcp_from_flange))
        return pose, height

    def _inspect(self, task: CornerTask, record: CornerRecord, ctx: dict[str, Any]) -> Phase:
        from app.vision.seam_path import centerline_from_mask, centerline_to_base

        frames = self.settings.seam_look_frames if not record.passes else 1
        frame = self.station.wrist_camera.capture_mean(frames)
        base_from_flange = self.station.robot.state().base_from_flange
        t0 = self.clock()
        segmenter = self.station.segmenter
        detections = [
            d for d in segmenter.predict(frame.image) if d.score >= self.settings.min_seam_score
        ]
        camera = self.station.wrist_camera.model
        base_from_camera = base_from_flange @ camera.flange_from_camera
        leftovers = []
        gate = self.settings.min_leftover_score
        if record.passes and gate is not None and hasattr(segmenter, "along_line"):
            ends = self._seam_line_px(task, ctx["corner"], ctx["direction"], base_from_camera)
            if ends is not None:
                leftovers = [d for d in segmenter.along_line(frame.image, *ends) if d.score >= gate]
        inspection: dict[str, Any] = {
            "pass": record.passes,
            "segment_s": round(self.clock() - t0, 4),
            "detections": [
                {"score": float(d.score), "box": [float(v) for v in d.box]} for d in detections
            ],
        }
        if leftovers:
            inspection["leftovers_along_line"] = [
                {"score": float(d.score), "area_px": int(np.count_nonzero(d.mask))}
                for d in leftovers
            ]
            detections = detections + leftovers
        record.inspections.append(inspection)
        half = self.settings.swept_half_width_m
        if record.passes and half is not None and ctx.get("swept_xy"):
            from scipy.spatial import cKDTree

            swept = cKDTree(np.concatenate(ctx["swept_xy"]))
            kept, on_band = [], []
            for d in detections:
                share = swept_share(d.mask, camera, base_from_camera, task, swept, half)
                (on_band if share >= ON_BAND_SHARE else kept).append(d)
            if on_band:
                inspection["on_swept_band"] = [
                    {"score": float(d.score), "area_px": int(np.count_nonzero(d.mask))}
                    for d in on_band
                ]
            detections = kept
        seam_mask, off_line = self._on_seam_line(
            detections, camera, base_from_camera, task, ctx["corner"], ctx["direction"]
        )
        inspection["off_seam_line"] = off_line
        if seam_mask is None and off_line and not record.passes and "reaimed_m" not in ctx:
            shift = self._reaim_shift(detections, camera, base_from_camera, task, ctx)
            if shift is not None:
                # the located corner was off across the seam: look again from above the seam
                # the wrist camera sees, and judge that look against the corrected line
                ctx["reaimed_m"] = float(np.linalg.norm(shift))
                ctx["corner"] = ctx["corner"] + np.array([*shift, 0.0])
                ctx["view_tcp_pose"], _ = self._view_pose(task, ctx["corner"], ctx["direction"])
                inspection["reaimed_m"] = round(ctx["reaimed_m"], 5)
                record.located["reaimed_from_wrist_m"] = round(ctx["reaimed_m"], 5)
                self._wrist_overlay(record, frame.image, None, None)
                return Phase.APPROACH
        if seam_mask is None:
            self._wrist_overlay(record, frame.image, None, None)
            record.message = "no seam seen" if record.passes else "no seam seen on the first look"
            if off_line:
                record.message += f" ({off_line} detection(s) off the seam line ignored)"
            if inspection.get("on_swept_band"):
                n_band = len(inspection["on_swept_band"])
                record.message += f" ({n_band} detection(s) on the band already cut, not cut again)"
            return Phase.DONE
        if record.passes >= self.settings.max_passes:
            # the look that stopped the run is the one the person who takes over must see
            self._wrist_overlay(record, frame.image, seam_mask, None)
            record.message = f"seam still seen after {record.passes} passes (pass limit)"
            return Phase.FLAGGED
        best = seam_mask
        # After a pass the seam's centerline has been cut; what is left is flash the cut's
        # edge missed: slivers along one side, blobs, a bulge's edges. Its own centerline
        # (that of a sliver, or across the seam for a blob) is not where the seam runs, so it
        # is cut like any leftover, in lanes along the located seam through every speck.
        residual = record.passes > 0
        if residual:
            pixels = np.argwhere(np.asarray(best.mask) > 0)[:, ::-1].astype(np.float64)
            on_plane = back_project_to_plane(
                camera, pixels, base_from_camera, task.profile_height_m
            )
            cuts = residual_cuts(
                on_plane,
                ctx["direction"],
                self.settings.min_residual_pass_m,
                self.settings.residual_lane_m,
            )
            points = np.concatenate(cuts)
            lines_px = [
                camera.project(transform_points(invert(base_from_camera), cut)) for cut in cuts
            ]
            inspection["residual"] = True
            inspection["residual_cuts"] = len(cuts)
        else:
            try:
                path = centerline_from_mask(best.mask)
            except (InputError, NothingFoundError) as exc:
                # the first look must show one seam strip, not specks
                record.message = f"seam mask gives no usable path: {exc}"
                return Phase.FLAGGED
            centerline_px = np.asarray(path.centerline_px, dtype=np.float64)
            points = centerline_to_base(
                centerline_px, camera, base_from_flange, task.profile_height_m
            )
            lines_px = [centerline_px]
            cuts = [points]
            side = self._side_cuts(best.mask, camera, base_from_camera, task, points, ctx)
            if side:
                cuts += side
                inspection["side_cuts"] = len(side)
        ctx["residual"] = residual
        self._wrist_overlay(record, frame.image, best, lines_px)
        # Leftovers after a pass are cut along the located seam whatever their own shape.
        problem = "" if ctx["residual"] else self._implausible(points, task, ctx["direction"])
        inspection["path_points"] = len(points)
        inspection["path_length_m"] = float(
            sum(np.sum(np.linalg.norm(np.diff(cut, axis=0), axis=1)) for cut in cuts)
        )
        if problem:
            record.message = f"implausible seam: {problem}"
            return Phase.FLAGGED
        ctx["cuts_base"] = cuts
        return Phase.PLAN

    def _wrist_overlay(
        self, record: CornerRecord, image: Any, seam: Any, lines_px: list[Any] | None
    ) -> None:
        """This look's wrist image with the seam and the cut lines, into the run report."""
        if self.reporter:
            name = self.reporter.wrist_overlay(record, image, seam, lines_px, record.passes)
            if name:
                record.images.append(name)

    def _side_cuts(
        self,
        mask: Any,
        camera: Any,
        base_from_camera: NDArray[np.float64],
        task: CornerTask,
        centerline: NDArray[np.float64],
        ctx: dict[str, Any],
    ) -> list[NDArray[np.float64]]:
        """Cuts beside the seam cut over the mask's flash farther than half a lane from the
        centerline: the seam cut clears one lane (the cutter's width less its placement
        error), and a seam wider than that, or a bulge, keeps its edges otherwise — slivers
        too thin for the next look to see. They are planned like leftovers (``residual_cuts``:
        grouped, split into lanes, along the located seam)."""
        gate = self.settings.min_side_flash_m2
        if gate is None:
            return []
        from scipy.spatial import cKDTree

        lane = self.settings.residual_lane_m
        pixels = np.argwhere(np.asarray(mask) > 0)[:, ::-1].astype(np.float64)
        on_plane = back_project_to_plane(camera, pixels, base_from_camera, task.profile_height_m)
        # the centerline at 0.2 mm spacing, so the nearest vertex is the nearest point
        seg = np.linalg.norm(np.diff(centerline, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.linspace(0.0, s[-1], max(2, int(s[-1] / 0.0002) + 1))
        dense = np.column_stack([np.interp(t, s, centerline[:, k]) for k in range(2)])
        dist, _ = cKDTree(dense).query(on_plane[:, :2])
        outside = on_plane[dist > lane / 2]
        if len(outside) < 2:
            return []
        # the area the outside pixels cover on the plane (their footprint, one pixel each)
        px_area = float(np.median(np.linalg.norm(np.diff(on_plane[:50, :2], axis=0), axis=1)))
        if len(outside) * max(px_area, 1e-5) ** 2 < gate:
            return []
        return residual_cuts(outside, ctx["direction"], self.settings.min_residual_pass_m, lane)

    @staticmethod
    def _executed_passes(
        points: NDArray[np.float64], waypoints: NDArray[np.int64], ctx: dict[str, Any]
    ) -> list[ExecutedPass]:
        """The pass's executed tool-tip points, split by the cut they belong to: the seam cut
        (planned first) follows the seam, and its error against the true seam is the path's;
        leftover and side cuts are aimed at flash beside it."""
        if ctx.get("residual"):
            return [ExecutedPass("residual", points)]
        seam = np.asarray(waypoints) < ctx["seam_waypoints"]
        passes = [ExecutedPass("seam", points[seam])]
        if not seam.all():
            passes.append(ExecutedPass("residual", points[~seam]))
        return passes

    def _miter_ends(
        self, task: CornerTask, corner: NDArray[np.float64], direction: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The located miter's two ends on the top face, each ``view_margin_m`` beyond it (2, 3)."""
        miter = task.profile_width_m * np.sqrt(2.0)
        margin = self.settings.view_margin_m
        z = task.profile_height_m
        d = np.asarray(direction[:2], dtype=np.float64)
        return np.array(
            [[*(corner[:2] - d * margin), z], [*(corner[:2] + d * (miter + margin)), z]]
        )

    def _seam_line_px(
        self,
        task: CornerTask,
        corner: NDArray[np.float64],
        direction: NDArray[np.float64],
        base_from_camera: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The located miter (plus the view margin past each end) in the wrist image, px; None
        when it does not project in front of the camera."""
        camera = self.station.wrist_camera.model
        ends = self._miter_ends(task, corner, direction)
        px = np.asarray(camera.project(transform_points(invert(base_from_camera), ends)))
        if not np.all(np.isfinite(px)) or np.linalg.norm(px[1] - px[0]) < 1.0:
            return None
        return px[0], px[1]

    def _on_seam_line(
        self,
        detections: list[Any],
        camera: Any,
        base_from_camera: NDArray[np.float64],
        task: CornerTask,
        corner: NDArray[np.float64],
        direction: NDArray[np.float64],
    ) -> tuple[Any | None, int]:
        """The union of the detections that lie along the miter the fixed camera located.

        The fixed camera already knows where the seam runs to ~1-2 mm; a mask elsewhere in the
        wrist view (a groove, an edge, a reflection) is not flash on this corner, so it is
        neither cut nor allowed to hide the real seam behind a higher score."""
        miter = task.profile_width_m * np.sqrt(2.0)
        d = np.asarray(direction[:2], dtype=np.float64)
        n = np.array([-d[1], d[0]])
        corridor = self.settings.seam_corridor_m
        kept, off_line = [], 0
        for det in sorted(detections, key=lambda x: -x.score):
            rel = _on_plane(det.mask, camera, base_from_camera, task, corner, 500)
            if len(rel) == 0:
                continue
            along, across = rel @ d, np.abs(rel @ n)
            inside = (across < corridor) & (along > -corridor) & (along < miter + corridor)
            if np.mean(inside) >= 0.5:
                kept.append(det)
            else:
                off_line += 1
        if not kept:
            return None, off_line
        # Pieces of a broken seam come as separate detections and are joined; a second
        # detection of the same piece (overlapping the first) would only blur its edges.
        union = np.asarray(kept[0].mask) > 0
        for det in kept[1:]:
            m = np.asarray(det.mask) > 0
            if np.count_nonzero(m & union) < 0.2 * np.count_nonzero(m):
                union = union | m
        vs, us = np.nonzero(union)
        box = (float(us.min()), float(vs.min()), float(us.max() + 1), float(vs.max() + 1))
        return SeamMask(union, max(det.score for det in kept), box, len(kept)), off_line

    def _reaim_shift(
        self,
        detections: list[Any],
        camera: Any,
        base_from_camera: NDArray[np.float64],
        task: CornerTask,
        ctx: dict[str, Any],
    ) -> NDArray[np.float64] | None:
        """How far (base-frame xy, m) to move the located seam line across itself onto the
        best detection that runs parallel to it just beside the corridor, or None.

        Why: the fixed camera locates the corner to ~1-2 mm, but on seed 31 of the sim demo
        it put two corners 8-9 mm off across the seam (why is not known yet): the wrist
        camera then saw the whole seam beside the corridor, and the corner was left uncut
        as if clean. A groove or an edge runs along a member, 45
        degrees off the seam; a line parallel to the seam farther than ``reaim_max_m``
        is not taken for it either."""
        limit = self.settings.reaim_max_m
        if limit is None:
            return None
        miter = task.profile_width_m * np.sqrt(2.0)
        d = np.asarray(ctx["direction"][:2], dtype=np.float64)
        n = np.array([-d[1], d[0]])
        for det in sorted(detections, key=lambda x: -x.score):
            rel = _on_plane(det.mask, camera, base_from_camera, task, ctx["corner"], 2000)
            if len(rel) < 10:
                continue
            centre = rel.mean(axis=0)
            _, _, vt = np.linalg.svd(rel - centre, full_matrices=False)
            axis = vt[0]
            angle = float(np.arccos(np.clip(abs(float(axis @ d)), 0.0, 1.0)))
            along = rel @ d
            offset = float(np.median(rel @ n))
            long_enough = float(np.ptp(along)) >= 0.5 * miter
            # the corner can be as far off along the seam as across it
            on_miter = along.min() > -limit and along.max() < miter + limit
            if (
                angle <= self.settings.reaim_angle_rad
                and abs(offset) <= limit
                and long_enough
                and on_miter
            ):
                out: NDArray[np.float64] = offset * n
                return out
        return None

    def _implausible(
        self, points: NDArray[np.float64], task: CornerTask, direction: NDArray[np.float64]
    ) -> str:
        """A seam that is far from where the fixed camera put it is not cut: better a flag."""
        if record_len := float(np.sum(np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1))):
            miter = task.profile_width_m * np.sqrt(2.0)
            high = self.settings.max_seam_length
            if record_len > high * miter:
                return f"length {record_len * 1e3:.0f} mm > {high:.1f} x miter {miter * 1e3:.0f} mm"
        chord = points[-1, :2] - points[0, :2]
        if np.linalg.norm(chord) > 1e-3:
            cos = abs(float(np.dot(chord / np.linalg.norm(chord), direction)))
            angle = float(np.arccos(np.clip(cos, -1.0, 1.0)))
            if angle > self.settings.max_direction_error_rad:
                return f"direction {np.degrees(angle):.0f} deg off the located seam"
        return ""

    # ------------------------------------------------------------------ motion
    def _move_to_view(self, tcp_pose: NDArray[np.float64]) -> None:
        """Joint move to the viewing pose: the IK solution nearest the current joints, so the
        arm never swings through another branch between corners."""
        robot = self.station.robot
        q = robot.kinematics.ik_pose_nearest(tcp_pose, robot.state().q)
        if q is None:
            raise SafetyError(f"viewing pose {np.round(tcp_pose, 4).tolist()} is out of reach")
        robot.move_joints(q, self.settings.approach_joint_speed, self.settings.approach_joint_accel)

    def _clean(self, toolpath: Any) -> None:
        """Tool on, path, tool off. The path was validated whole by ``move_path`` before any
        motion; on any fault the tool goes off and motion stops before the error propagates."""
        robot, tool = self.station.robot, self.station.tool
        try:
            tool.enable()
            robot.move_path(toolpath)
        except BaseException:
            self._safe_stop()
            raise
        tool.disable()

    def _safe_stop(self) -> None:
        # Stopping must try every device even when one of them is the one that failed.
        for action in (self.station.robot.stop, self.station.tool.disable):
            with contextlib.suppress(Exception):
                action()
