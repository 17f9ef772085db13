"""The run report: report.json, overlay PNGs and an HTML summary a person reads first."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.io_utils import write_image, write_json, write_text

GREEN = (60, 200, 60)
RED = (40, 40, 230)
CYAN = (230, 200, 40)


class RunReporter:
    """Writes overlays as the cycle runs and the summary at the end (and after a fault)."""

    def __init__(self, out_dir: Path, max_fixed_width: int = 960) -> None:
        self.out_dir = Path(out_dir)
        self.images_dir = self.out_dir / "overlays"
        self.images_dir.mkdir(parents=True, exist_ok=True)
        self.max_fixed_width = max_fixed_width

    # ------------------------------------------------------------------ overlays
    def fixed_overlay(self, record: Any, image: NDArray[np.uint8], result: Any) -> str | None:
        from app.vision.corner_locator import draw_corner

        canvas = image.copy() if result is None else draw_corner(image.copy(), result)
        if result is None:
            cv2.putText(canvas, "no corner found", (20, 50), cv2.FONT_HERSHEY_SIMPLEX, 1.4, RED, 3)
        scale = min(1.0, self.max_fixed_width / canvas.shape[1])
        if scale < 1.0:
            canvas = cv2.resize(canvas, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        name = f"{record.task.key}_fixed.png"
        write_image(self.images_dir / name, canvas)
        return f"overlays/{name}"

    def wrist_overlay(
        self,
        record: Any,
        image: NDArray[np.uint8],
        detection: Any,
        lines_px: list[NDArray[np.float64]] | None,
        pass_no: int,
    ) -> str | None:
        """The wrist image with the seam mask tinted and the cut lines (pixels) drawn."""
        canvas = image.copy()
        if detection is not None:
            mask = np.asarray(detection.mask, dtype=bool)
            tint = canvas.astype(np.float32)
            tint[mask] = 0.5 * tint[mask] + 0.5 * np.array(CYAN, np.float32)
            canvas = tint.astype(np.uint8)
        for line in lines_px or []:
            if len(line) > 1:
                pts = np.round(np.asarray(line) * 4).astype(np.int32).reshape(-1, 1, 2)
                cv2.polylines(canvas, [pts], False, RED, 1, cv2.LINE_AA, shift=2)
        label = f"{record.task.key} look {pass_no}: " + (
            f"seam {detection.score:.2f}" if detection is not None else "no seam"
        )
        cv2.putText(canvas, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, GREEN, 1, cv2.LINE_AA)
        name = f"{record.task.key}_wrist{pass_no}.png"
        write_image(self.images_dir / name, canvas)
        return f"overlays/{name}"

    # ------------------------------------------------------------------ summary
    def write(self, report: dict[str, Any]) -> Path:
        write_json(self.out_dir / "report.json", report)
        write_text(self.out_dir / "index.html", render_html(report))
        return self.out_dir / "report.json"


def _summary_rows(report: dict[str, Any]) -> str:
    rows = []
    for c in report["corners"]:
        status = html.escape(str(c["status"]))
        colour = {"clean": "#2a2", "flagged": "#c80", "failed": "#c22"}.get(c["status"], "#666")
        rms = c.get("path_rms_error_mm")
        residual = c.get("residual_flash_mm2")
        left = "" if residual is None else f"{residual:.2f}"
        by_pass = [i["sim_flash_left_mm2"] for i in c["inspections"] if "sim_flash_left_mm2" in i]
        if len(by_pass) > 1:  # the sim's flash left after each pass: which passes cut nothing
            left += " (after each pass: " + ", ".join(f"{v:.2f}" for v in by_pass) + ")"
        rows.append(
            "<tr>"
            f"<td>{html.escape(c['key'])}</td>"
            f"<td style='color:{colour};font-weight:bold'>{status}</td>"
            f"<td>{'yes' if c['clean'] else 'no'}</td>"
            f"<td>{c['passes']}</td>"
            f"<td>{'' if rms is None else f'{rms:.3f}'}</td>"
            f"<td>{left}</td>"
            f"<td>{c['timings_s'].get('total', 0.0):.2f}</td>"
            f"<td>{html.escape(c.get('message', ''))}</td>"
            "</tr>"
        )
    return "\n".join(rows)


def _gallery(report: dict[str, Any]) -> str:
    parts = []
    for c in report["corners"]:
        imgs = "".join(
            f"<img src='{html.escape(p)}' style='max-height:220px;margin:2px'>" for p in c["images"]
        )
        parts.append(
            f"<div><h3>{html.escape(c['key'])} — {html.escape(c['status'])}</h3>{imgs}</div>"
        )
    return "\n".join(parts)


def render_html(report: dict[str, Any]) -> str:
    s = report.get("summary", {})
    config = html.escape(str(report.get("config", "")))
    status = html.escape(str(report.get("status", "")))
    summary = "".join(
        f"<li>{html.escape(str(k))}: {html.escape(str(v))}</li>" for k, v in s.items()
    )
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>seampath run</title>
<style>body{{font-family:sans-serif;margin:20px}} table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:3px 8px;font-size:13px}}</style></head>
<body><h1>seampath cleaning run</h1>
<p>config: {config} — {status}</p>
<ul>{summary}</ul>
<table><tr><th>corner</th><th>status</th><th>clean</th><th>passes</th>
<th>path RMS (mm)</th><th>residual flash (mm²)</th><th>time (s)</th><th>message</th></tr>
{_summary_rows(report)}
</table>
<h2>Overlays</h2>
{_gallery(report)}
</body></html>
"""
