"""A toolpath as a URScript program, and a checker for such programs.

The program: ``def name():`` and ``end`` in column 1, the body indented two spaces; first
``set_tcp`` and ``set_payload``, then the tool output off, then one ``movel`` per waypoint in
SI units (m, rad, m/s, m/s^2), the tool switched with ``set_standard_digital_out`` where the
toolpath's ``tool_on`` changes (the arm is at rest there: blend 0), and the tool off at the
end.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from app.planning.toolpath import Toolpath

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_MOVEL = re.compile(
    rf"^  movel\(p\[({_NUM}), ({_NUM}), ({_NUM}), ({_NUM}), ({_NUM}), ({_NUM})\], "
    rf"a=({_NUM}), v=({_NUM}), r=({_NUM})\)$"
)
_TCP = re.compile(
    rf"^  set_tcp\(p\[({_NUM}), ({_NUM}), ({_NUM}), ({_NUM}), ({_NUM}), ({_NUM})\]\)$"
)
_PAYLOAD = re.compile(rf"^  set_payload\(({_NUM}), \[({_NUM}), ({_NUM}), ({_NUM})\]\)$")
_DOUT = re.compile(r"^  set_standard_digital_out\((\d+), (True|False)\)$")
_SLEEP = re.compile(rf"^  sleep\(({_NUM})\)$")
_DEF = re.compile(r"^def ([A-Za-z_][A-Za-z0-9_]*)\(\):$")

# plausible ranges in SI units: a program in millimetres or degrees falls outside them
MAX_REACH_M = 2.0  # UR5e reach is 0.85 m; anything beyond 2 m is a unit error
MAX_SPEED_MPS = 3.0
MAX_ACCEL_MPS2 = 20.0
MAX_BLEND_M = 0.5
MAX_PAYLOAD_KG = 5.0  # UR5e rated payload
MAX_TCP_OFFSET_M = 0.5


def _f(value: float) -> str:
    if not math.isfinite(value):
        raise ValueError(f"URScript: refusing to write a non-finite number ({value})")
    return f"{value:.6f}"


def _pose(values: Sequence[float]) -> str:
    return "p[" + ", ".join(_f(float(v)) for v in values) + "]"


def toolpath_to_urscript(
    toolpath: Toolpath,
    tcp_pose: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    payload_kg: float = 1.0,
    payload_cog_m: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    tool_output: int = 0,
    tool_spinup_s: float = 0.5,
    name: str = "seampath_clean",
) -> str:
    """Render ``toolpath`` as a URScript program (text ending in a newline).

    ``tcp_pose``: the TCP in the flange frame [x, y, z, rx, ry, rz] (m, rad);
    ``payload_kg`` and ``payload_cog_m``: the tool's mass and centre of gravity (flange frame);
    ``tool_output``: the standard digital output (0-7) that runs the tool; ``tool_spinup_s``:
    wait after switching it on, before moving.
    """
    if not _DEF.match(f"def {name}():"):
        raise ValueError(f"name: expected a URScript identifier, got {name!r}")
    if not 0 <= tool_output <= 7:
        raise ValueError(f"tool_output: expected a standard digital output 0-7, got {tool_output}")
    if len(tcp_pose) != 6 or len(payload_cog_m) != 3:
        raise ValueError("tcp_pose: expected 6 values and payload_cog_m 3")
    lines = [f"def {name}():"]
    body = [
        f"set_tcp({_pose(tcp_pose)})",
        f"set_payload({_f(payload_kg)}, [{', '.join(_f(float(c)) for c in payload_cog_m)}])",
        f"set_standard_digital_out({tool_output}, False)",
    ]
    tool = False
    for i in range(len(toolpath)):
        on = bool(toolpath.tool_on[i])
        if on != tool:
            body.append(f"set_standard_digital_out({tool_output}, {on})")
            if on and tool_spinup_s > 0:
                body.append(f"sleep({_f(tool_spinup_s)})")
            tool = on
        body.append(
            f"movel({_pose(toolpath.poses[i])}, a={_f(float(toolpath.accelerations[i]))}, "
            f"v={_f(float(toolpath.speeds[i]))}, r={_f(float(toolpath.blend_radii[i]))})"
        )
    if tool:
        body.append(f"set_standard_digital_out({tool_output}, False)")
    lines.extend("  " + b for b in body)
    lines.append("end")
    return "\n".join(lines) + "\n"


def check_urscript(text: str) -> list[str]:
    """Everything wrong with a program written by :func:`toolpath_to_urscript`; empty if none.

    Structure (def/end in column 1, body indented, set_tcp and set_payload before any motion,
    one known statement per line), numbers (finite, SI-plausible: positions within 2 m,
    rotation vectors within 2 pi, 0 < v <= 3 m/s, 0 < a <= 20 m/s^2, 0 <= r <= 0.5 m, payload
    <= 5 kg), and the tool left off at the end.
    """
    problems: list[str] = []
    if re.search(r"\b(nan|inf|infinity)\b", text, flags=re.IGNORECASE):
        problems.append("contains NaN or inf")
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) < 3:
        return [*problems, f"expected def, a body and end; got {len(lines)} lines"]
    if not _DEF.match(lines[0]):
        problems.append(f"line 1: expected 'def name():' in column 1, got {lines[0]!r}")
    if lines[-1] != "end":
        problems.append(f"last line: expected 'end' in column 1, got {lines[-1]!r}")
    seen_tcp = seen_payload = False
    tool_state: dict[int, bool] = {}
    moves = 0
    for no, line in enumerate(lines[1:-1], start=2):
        if not line.startswith("  ") or line.startswith("   "):
            problems.append(f"line {no}: expected the body indented by two spaces")
            continue
        if m := _TCP.match(line):
            values = [float(v) for v in m.groups()]
            if np.linalg.norm(values[:3]) > MAX_TCP_OFFSET_M:
                problems.append(f"line {no}: TCP offset over {MAX_TCP_OFFSET_M} m (units?)")
            seen_tcp = True
        elif m := _PAYLOAD.match(line):
            mass = float(m.group(1))
            if not 0 <= mass <= MAX_PAYLOAD_KG:
                problems.append(f"line {no}: payload {mass} kg outside 0-{MAX_PAYLOAD_KG} kg")
            seen_payload = True
        elif m := _DOUT.match(line):
            channel = int(m.group(1))
            if channel > 7:
                problems.append(f"line {no}: digital output {channel} is not 0-7")
            tool_state[channel] = m.group(2) == "True"
        elif m := _SLEEP.match(line):
            if not 0 <= float(m.group(1)) <= 60:
                problems.append(f"line {no}: sleep outside 0-60 s")
        elif m := _MOVEL.match(line):
            moves += 1
            if not (seen_tcp and seen_payload):
                problems.append(f"line {no}: movel before set_tcp and set_payload")
            v = [float(x) for x in m.groups()]
            if np.linalg.norm(v[:3]) > MAX_REACH_M:
                problems.append(f"line {no}: position {np.linalg.norm(v[:3]):.3f} m from base")
            if np.linalg.norm(v[3:6]) > 2 * np.pi + 1e-6:
                problems.append(f"line {no}: rotation vector longer than 2 pi (degrees?)")
            a, speed, r = v[6:]
            if not 0 < a <= MAX_ACCEL_MPS2:
                problems.append(f"line {no}: a={a} outside (0, {MAX_ACCEL_MPS2}] m/s^2")
            if not 0 < speed <= MAX_SPEED_MPS:
                problems.append(f"line {no}: v={speed} outside (0, {MAX_SPEED_MPS}] m/s")
            if not 0 <= r <= MAX_BLEND_M:
                problems.append(f"line {no}: r={r} outside [0, {MAX_BLEND_M}] m")
        else:
            problems.append(f"line {no}: unexpected statement {line.strip()!r}")
    if moves == 0:
        problems.append("no movel in the program")
    if not seen_tcp or not seen_payload:
        problems.append("set_tcp and set_payload: expected both")
    if any(tool_state.values()):
        problems.append("the tool is left on at the end")
    return problems
