"""The run summary a person reads first (report.json "summary", the HTML list)."""

from __future__ import annotations

from app.run_cycle import summarise


def _corner(status: str, passes: int, rms: float | None, clean: bool) -> dict:
    return {
        "status": status,
        "passes": passes,
        "clean": clean,
        "path_rms_error_mm": rms,
        "timings_s": {"total": 2.0},
    }


def test_summary_counts_corners_passes_and_path_error() -> None:
    corners = [
        _corner("clean", 1, 0.1, True),
        _corner("clean", 2, 0.3, True),
        _corner("clean", 1, None, True),
        _corner("flagged", 0, None, False),
    ]
    s = summarise(corners)
    assert (s["corners"], s["clean"], s["flagged"], s["no_flash_left"]) == (4, 3, 1, 3)
    assert s["passes_histogram"] == {"0": 1, "1": 2, "2": 1} and s["max_passes"] == 2
    assert s["path_rms_error_mm_mean"] == 0.2 and s["path_rms_error_mm_max"] == 0.3
