"""3D weld-bead segmentation and grinding plans from a depth camera's point cloud.

  seampath bead segment CLOUD [--weights W] [--method pointnet|classical] [--units m|mm] --out LABELS.npy
  seampath bead plan CLOUD [--weights W] [--method pointnet|classical] [--units m|mm] --out PLAN.json

CLOUD: .ply, .pcd, .xyz or .npy; its units are detected from extent and spacing unless
declared. ``segment`` writes one uint8 label per input point, in input order (1 = bead).
``plan`` writes JSON with ``centerline_m`` (on the part surface, ordered, cloud frame, metres),
``height_m`` per centerline point and ``passes`` (the grinding toolpaths), plus PLAN.script
(URScript) and PLAN.png (picture) beside it. No bead: exit 3 and no toolpath.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    for name, help_text in (
        ("segment", "label every point bead (1) or not (0)"),
        ("plan", "bead centerline, height and grinding toolpath"),
    ):
        p = sub.add_parser(name, help=help_text)
        p.add_argument("cloud", help="point cloud file (.ply .pcd .xyz .npy)")
        p.add_argument("--out", required=True, help="output file (.npy labels / .json plan)")
        p.add_argument("--weights", default="models/weights/bead.pt", help="bead PointNet weights")
        p.add_argument("--method", choices=["pointnet", "classical"], default="pointnet",
                       help="segmenter: the PointNet or the geometric baseline")  # fmt: skip
        p.add_argument("--units", choices=["m", "mm"], default=None,
                       help="units of the file (default: detected)")  # fmt: skip
        if name == "plan":
            p.add_argument("--max-cut", type=float, default=0.5e-3,
                           help="material removed per grinding pass (m)")  # fmt: skip
            p.add_argument("--no-picture", action="store_true", help="skip the PNG")


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import numpy as np

    from app.bead.io import load_cloud
    from app.errors import InputError
    from app.io_utils import atomic_write, write_json, write_text

    out = Path(args.out)
    if args.action == "segment" and out.suffix.lower() != ".npy":
        raise InputError(f"--out: expected a .npy file for labels, got {out.name!r}")
    if args.action == "plan" and out.suffix.lower() != ".json":
        raise InputError(f"--out: expected a .json file for the plan, got {out.name!r}")
    if args.action == "plan" and not (0 < args.max_cut <= 5e-3):
        raise InputError(f"--max-cut: expected 0 < metres <= 0.005, got {args.max_cut}")
    t0 = time.perf_counter()
    cloud = load_cloud(args.cloud, units=args.units)
    if args.method == "pointnet" and not Path(args.weights).is_file():
        raise InputError(f"--weights: {args.weights}: bead model weights not found")

    # The numpy PointNet (same weights, same labels as models.bead.infer): torch's import
    # alone is 1.8-2.8 s of a cold run on this CPU.
    from app.bead.pointnet_numpy import segment_points

    points = cloud.points
    if args.action == "plan":
        from app.bead.plan import thin_for_planning

        points = thin_for_planning(points)
    labels, pf, used = segment_points(points, weights=args.weights, method=args.method)
    t_seg = time.perf_counter() - t0
    if args.action == "segment":
        atomic_write(out, lambda tmp: np.save(tmp, labels.astype(np.uint8)))
        print(
            f"{out}: {len(labels)} labels, {int(labels.sum())} bead points ({used}), {t_seg:.2f} s"
        )
        return 0

    from app.bead.plan import PlanSettings, grinding_toolpath, robot_check, trace_bead
    from app.errors import NothingFoundError

    settings = PlanSettings(max_cut_m=args.max_cut)
    try:
        plan = trace_bead(pf.geometry, labels)
    except NothingFoundError:
        if not args.no_picture:
            from app.bead.imaging import plan_picture

            plan_picture(
                out.with_suffix(".png"), pf.geometry, labels, None, title=Path(args.cloud).name
            )
        raise
    toolpath = grinding_toolpath(plan, settings)
    t_plan = time.perf_counter() - t0
    from app.planning.urscript import toolpath_to_urscript

    script_path = out.with_suffix(".script")
    write_text(script_path, toolpath_to_urscript(toolpath, name="seampath_grind"))
    passes = []
    for k in range(int(toolpath.metadata["passes"])):
        sel = toolpath.pass_index == k
        passes.append(
            {
                "index": k,
                "leaves_m": toolpath.metadata["leaves_m"][k],
                "poses": toolpath.poses[sel].tolist(),
                "speeds": toolpath.speeds[sel].tolist(),
                "blend_radii": toolpath.blend_radii[sel].tolist(),
            }
        )
    result = {
        "cloud": str(args.cloud),
        "units_in_file": cloud.units,
        "units_source": cloud.units_source,
        "frame": "cloud (input) frame, metres",
        "points": len(cloud),
        "points_planned": len(points),
        "bead_points_planned": int(labels.sum()),
        "segmenter": used,
        "centerline_m": plan.centerline_m.tolist(),
        "height_m": plan.height_m.tolist(),
        "width_m": plan.width_m.tolist(),
        "normals": plan.normals.tolist(),
        "length_m": plan.length_m,
        "max_height_m": float(plan.height_m.max()),
        "passes": passes,
        "toolpath": toolpath.to_dict(),
        "urscript": script_path.name,
        "robot_validation": robot_check(toolpath),
        "seconds": {"segment": round(t_seg, 3), "plan_total": round(t_plan, 3)},
    }
    if not args.no_picture:
        from app.bead.imaging import plan_picture

        pic = plan_picture(
            out.with_suffix(".png"),
            pf.geometry,
            labels,
            plan,
            title=Path(args.cloud).name,
            max_cut_m=args.max_cut,
        )
        result["picture"] = pic.name
    write_json(out, result)
    print(
        f"{out}: bead {plan.length_m * 1e3:.1f} mm long, max height "
        f"{plan.height_m.max() * 1e3:.2f} mm, {len(passes)} passes, {t_plan:.2f} s"
    )
    return 0
