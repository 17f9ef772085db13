"""URScript rendering and its checker; geometry validation catches broken toolpaths."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from app.errors import SafetyError
from app.planning import PlannerConfig, Toolpath, check_urscript, plan, toolpath_to_urscript
from app.planning.validate import require_valid_geometry, validate_geometry


@pytest.fixture
def toolpath() -> Toolpath:
    t = np.linspace(0.0, 1.0, 40)
    pts = np.column_stack([0.4 + 0.1 * t, -0.2 + 0.01 * np.sin(3 * t), np.full(40, 0.0828)])
    return plan(pts, [0.0, 0.0, 1.0], PlannerConfig(pass_depths_m=(0.0, 0.0004)))


def test_program_structure_and_checker(toolpath: Toolpath) -> None:
    text = toolpath_to_urscript(toolpath, (0.0, 0.0, 0.16, 0.0, 0.0, 0.0), 1.3, (0, 0, 0.05))
    assert check_urscript(text) == []
    lines = text.splitlines()
    assert lines[0] == "def seampath_clean():" and lines[-1] == "end"
    assert lines[1].startswith("  set_tcp(") and lines[2].startswith("  set_payload(1.300000")
    assert all(ln.startswith("  ") for ln in lines[1:-1])
    moves = [ln for ln in lines if ln.lstrip().startswith("movel(")]
    assert len(moves) == len(toolpath)
    ons = [ln for ln in lines if "set_standard_digital_out(0, True)" in ln]
    assert len(ons) == 2  # one per pass
    switches = [ln for ln in lines if "set_standard_digital_out" in ln]
    assert switches[-1] == "  set_standard_digital_out(0, False)"  # off before the retreat
    # the tool switches on only after a stop (r=0) and before the first cutting move
    first_on = lines.index(ons[0])
    assert lines[first_on - 1].endswith("r=0.000000)")
    # SI: positions in metres as written
    first = re.findall(r"[-\d.]+", moves[0].split("p[")[1])[:3]
    np.testing.assert_allclose([float(v) for v in first], toolpath.positions[0], atol=1e-6)


def _break(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def test_checker_catches_broken_programs(toolpath: Toolpath) -> None:
    good = toolpath_to_urscript(toolpath, (0, 0, 0.16, 0, 0, 0), 1.0)
    x = f"{toolpath.poses[0, 0]:.6f}"
    cases = {
        "millimetres": _break(good, f"p[{x},", f"p[{float(x) * 1000:.6f},"),
        "nan": _break(good, f"p[{x},", "p[nan,"),
        "no tcp": _break(
            good, "  set_tcp(p[0.000000, 0.000000, 0.160000, 0.000000, 0.000000, 0.000000])\n", ""
        ),
        "indent": _break(
            good,
            "  movel(",
            "movel(",
        ),
        "no end": good.rstrip("\n").rsplit("\n", 1)[0] + "\n",
        "tool left on": "".join(good.rsplit("  set_standard_digital_out(0, False)\n", 1)),
        "speed": _break(good, "v=0.100000", "v=100.000000"),
        "payload": _break(good, "set_payload(1.000000", "set_payload(50.000000"),
        "unknown": _break(good, "  set_standard_digital_out(0, True)", '  popup("hi")'),
    }
    for name, text in cases.items():
        assert check_urscript(text), f"checker missed: {name}"


def test_writer_refuses_nan_and_bad_arguments(toolpath: Toolpath) -> None:
    poses = toolpath.poses.copy()
    poses[3, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        toolpath_to_urscript(replace(toolpath, poses=poses))
    with pytest.raises(ValueError, match="identifier"):
        toolpath_to_urscript(toolpath, name="bad name")
    with pytest.raises(ValueError, match="0-7"):
        toolpath_to_urscript(toolpath, tool_output=9)


def test_validate_geometry_catches_each_problem(toolpath: Toolpath) -> None:
    assert validate_geometry(toolpath) == []
    r = toolpath.blend_radii.copy()
    i = int(np.argmax(r))
    seg = np.linalg.norm(np.diff(toolpath.positions, axis=0), axis=1)
    r[i] = seg[i - 1 : i + 1].min()  # above half the shorter segment
    assert any("half the shorter" in p for p in validate_geometry(replace(toolpath, blend_radii=r)))
    r = toolpath.blend_radii.copy()
    r[0] = 0.001
    assert any("first and last" in p for p in validate_geometry(replace(toolpath, blend_radii=r)))
    v = toolpath.speeds.copy()
    v[5] = 0.0
    assert any("speeds" in p for p in validate_geometry(replace(toolpath, speeds=v)))
    poses = toolpath.poses.copy()
    poses[7] = poses[6]
    assert any("coincide" in p for p in validate_geometry(replace(toolpath, poses=poses)))
    poses = toolpath.poses.copy()
    poses[4, 2] = np.inf
    assert validate_geometry(replace(toolpath, poses=poses)) == [
        "poses: expected finite values, got NaN or inf"
    ]
    on = toolpath.tool_on.copy()
    on[0] = True
    assert any("transit" in p for p in validate_geometry(replace(toolpath, tool_on=on)))
    with pytest.raises(SafetyError, match="toolpath"):
        require_valid_geometry(replace(toolpath, speeds=v))
