"""The run report's HTML summary."""

from __future__ import annotations

from app.report import render_html


def _corner(key: str, inspections: list[dict], residual: float | None) -> dict:
    return {
        "key": key,
        "status": "clean",
        "clean": True,
        "passes": len(inspections) - 1,
        "path_rms_error_mm": 0.1234,
        "residual_flash_mm2": residual,
        "timings_s": {"total": 2.5},
        "message": "no seam seen <after> pass",
        "images": ["overlays/a.png"],
        "inspections": inspections,
    }


def test_summary_shows_the_flash_left_after_each_pass_and_escapes_text() -> None:
    report = {
        "config": "configs/station_sim.yaml",
        "status": "done",
        "summary": {"corners": 2},
        "corners": [
            _corner(
                "frame000_corner3",
                [{"sim_flash_left_mm2": 0.0}, {"sim_flash_left_mm2": 0.0}, {}],
                0.0,
            ),
            _corner("frame001_corner0", [{"sim_flash_left_mm2": 0.5}, {}], 0.5),
        ],
    }
    page = render_html(report)
    assert "0.00 (after each pass: 0.00, 0.00)" in page
    assert "<td>0.50</td>" in page  # one pass: nothing more to say
    assert "0.123" in page and "&lt;after&gt;" in page
