"""Reproduce the shipped seam model: ``make train-default`` (= ``python -m models.seam.train_default``).

Steps, each skipped when its output is already complete, so an interrupted run picks up where it
stopped (training resumes from its checkpoint):

1. synthetic wrist-camera sets from the scene renderer (``datasets.synthetic.wrist_set``):
   train and val before training, a fresh test set after it (three different seeds);
2. stage 1: configs/train_seam.yaml from scratch for ``--minutes`` on the first ``--train-n``
   training images (CPU, or the GPU when present);
3. stage 2: configs/train_seam_continue.yaml from stage 1's weights for ``--stage2-minutes`` on
   ``--stage2-train-n`` images (the same seed, so stage 1's images are among them), with the
   refiner's hard negatives; ``--stage2-minutes 0`` ships stage 1;
3b. stage 3: configs/train_seam_refiner.yaml (the refiner alone) from stage 2's weights for
   ``--stage3-minutes`` on stage 2's images plus a hard set of ``--hard-n`` images with many
   cleaned corners and imperfect passes (knife traces: the false seam the model confused most);
   ``--stage3-minutes 0`` skips it;
3c. stage 4: configs/train_seam_refiner_continue.yaml (the refiner alone, half the learning rate)
   from stage 3's weights for ``--stage4-minutes`` on stage 3's images plus a second hard set of
   ``--hard2-n`` images (half of them seams after an imperfect pass); ``--stage4-minutes 0``
   skips it;
3d. stage 5: the same recipe from stage 4's weights for ``--stage5-minutes`` on stage 4's images
   plus two sets of ``--alt-n`` images from the second, independent renderer
   (``datasets.synthetic.alt_wrist``: rounded, glossy beads, which our renderer does not draw);
   ``--stage5-minutes 0`` skips it;
3e. stage 6: configs/train_seam_refiner_zoom.yaml (the refiner alone, its crops sampled finer:
   scales 0.55-1.1 instead of 0.75-1.35) from stage 5's weights for ``--stage6-minutes`` on
   stage 2's images, the first hard set and the first alt set (the shipped run had those three
   at hand); ``--stage6-minutes 0`` skips it;
3f. stage 7: configs/train_seam_refiner_restyle.yaml (the refiner alone, a third of its seams
   painted in another look and some redrawn as smoother strips along the same line) from stage
   6's weights for ``--stage7-minutes`` on stage 6's images; ``--stage7-minutes 0`` skips it;
3g. stage 8: configs/train_seam_refiner_restyle_finish.yaml (the same at half the learning rate,
   a tenth of the seams restyled) from stage 7's weights for ``--stage8-minutes`` on the same
   images, to give our own sets back the sharpness stage 7 cost; ``--stage8-minutes 0`` skips it;
3h. stage 9: configs/train_seam_refiner_even.yaml (stage 7's recipe at a lower learning rate,
   most redrawn seams dead straight and evenly wide) from stage 8's weights for
   ``--stage9-minutes`` on the same images; ``--stage9-minutes 0`` skips it;
3i. stage 10: configs/train_seam_refiner_strip.yaml (stage 9's recipe, the refiner grown a row
   context, ``refine.StripContext``) from stage 9's weights for ``--stage10-minutes`` on the
   same images; ``--stage10-minutes 0`` skips it;
3j. stage 11: configs/train_seam_refiner_crop_dice.yaml (stage 10's recipe with the refiner's
   loss changed: a Dice per crop at weight 1, BCE weighted at the seam's edges) from stage
   10's weights for ``--stage11-minutes`` on the same images; ``--stage11-minutes 0`` skips it;
3k. stage 12: configs/train_seam_refiner_fine.yaml (stage 11's recipe, the refiner grown a
   residual block at full resolution, ``refine.FullResBlock``) from stage 11's weights for
   ``--stage12-minutes`` on the same images; ``--stage12-minutes 0`` skips it;
3l. stage 13: configs/train_seam_refiner_local.yaml (stage 12's recipe, the refiner grown a
   windowed row context, ``refine.LocalStripContext``) from stage 12's weights for
   ``--stage13-minutes`` on the same images plus two sets of ``--partly-n`` images rich in
   corners seen after an imperfect pass; ``--stage13-minutes 0`` skips it;
4. evaluation on the test set: the full model and, to show what each stage adds, the detector's
   own masks and a single refinement pass;
5. models/weights/seam.pt (float16, no optimizer state) and seam.json (the manifest).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "models" / "weights" / "seam.pt"
MANIFEST = WEIGHTS.with_suffix(".json")
CONFIG = REPO / "configs" / "train_seam.yaml"
CONFIG_STAGE2 = REPO / "configs" / "train_seam_continue.yaml"
CONFIG_STAGE3 = REPO / "configs" / "train_seam_refiner.yaml"
CONFIG_STAGE4 = REPO / "configs" / "train_seam_refiner_continue.yaml"
CONFIG_STAGE6 = REPO / "configs" / "train_seam_refiner_zoom.yaml"
CONFIG_STAGE7 = REPO / "configs" / "train_seam_refiner_restyle.yaml"
CONFIG_STAGE8 = REPO / "configs" / "train_seam_refiner_restyle_finish.yaml"
CONFIG_STAGE9 = REPO / "configs" / "train_seam_refiner_even.yaml"
CONFIG_STAGE10 = REPO / "configs" / "train_seam_refiner_strip.yaml"
CONFIG_STAGE11 = REPO / "configs" / "train_seam_refiner_crop_dice.yaml"
CONFIG_STAGE12 = REPO / "configs" / "train_seam_refiner_fine.yaml"
CONFIG_STAGE13 = REPO / "configs" / "train_seam_refiner_local.yaml"
HARD_MIX = {"negative_fraction": 0.35, "partly_cleaned_fraction": 0.45}
HARD2_MIX = {"negative_fraction": 0.3, "partly_cleaned_fraction": 0.5}
PARTLY_MIX = {"negative_fraction": 0.1, "partly_cleaned_fraction": 0.7}
GENERATOR = "datasets.synthetic.wrist_set.write_wrist_set"
ALT_GENERATOR = "datasets.synthetic.alt_wrist.write_alt_wrist_set"
ALT_TUNE_SEED, ALT_TEST_SEED = 41, 31  # 60 images each


def _complete(
    path: Path, n: int, seed: int, mix: dict[str, float] | None = None, generator: str = GENERATOR
) -> bool:
    """True when ``path`` holds the set of ``n`` images drawn with ``seed`` and the fractions
    ``mix`` by ``generator`` (its marker file)."""
    marker = path / "seampath_set.json"
    if not (marker.is_file() and (path / "annotations.json").is_file()):
        return False
    try:
        info = json.loads(marker.read_text())
    except ValueError:
        return False
    return (
        info.get("n") == n
        and info.get("seed") == seed
        and info.get("mix") == mix
        and info.get("generator", GENERATOR) == generator
    )


def make_set(
    path: Path, n: int, seed: int, mix: dict[str, float] | None = None, alt: bool = False
) -> Path:
    """Render a wrist set unless the same one is already there (so a rerun resumes). ``mix``:
    ``negative_fraction`` / ``partly_cleaned_fraction`` other than the generator's defaults;
    ``alt``: from the second renderer (``datasets.synthetic.alt_wrist``) instead."""
    from app.io_utils import write_json
    from datasets.synthetic.alt_wrist import write_alt_wrist_set
    from datasets.synthetic.wrist_set import write_wrist_set

    generator = ALT_GENERATOR if alt else GENERATOR
    if not _complete(path, n, seed, mix, generator):
        if path.exists():
            shutil.rmtree(path)
        if alt:
            write_alt_wrist_set(path, n=n, seed=seed)
        else:
            write_wrist_set(path, n=n, seed=seed, **(mix or {}))
        marker = {"n": n, "seed": seed, "generator": generator, "mix": mix}
        write_json(path / "seampath_set.json", marker)
    return path


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def stage_table(weights: Path, data: Path, device: str) -> dict[str, Any]:
    """AP of the detector alone, + one refinement pass, + two (the shipped setting)."""
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import SeamSegmenter

    seg = SeamSegmenter.load(weights, device=device)
    ds = load_dataset(data)
    table = {}
    for name, refine, passes in (("detector_only", False, None), ("refine_1_pass", True, 1)):
        m = evaluate_segmenter(seg, ds, refine=refine, passes=passes)
        table[name] = {
            "segm": m["segm"],
            "mean_iou": m["mean_iou"],
            "ms_per_image": m["ms_per_image"],
        }
    return table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=82.0, help="stage 1 budget")
    parser.add_argument("--train-n", type=int, default=150, help="stage 1 training images")
    parser.add_argument("--stage2-minutes", type=float, default=90.0)
    parser.add_argument("--stage2-train-n", type=int, default=500)
    parser.add_argument("--stage3-minutes", type=float, default=60.0)
    parser.add_argument("--hard-n", type=int, default=300, help="stage 3's hard images")
    parser.add_argument("--hard-seed", type=int, default=505)
    parser.add_argument("--stage4-minutes", type=float, default=38.5)
    parser.add_argument("--hard2-n", type=int, default=300, help="stage 4's second hard set")
    parser.add_argument("--hard2-seed", type=int, default=606)
    parser.add_argument("--stage5-minutes", type=float, default=60.0)
    parser.add_argument("--alt-n", type=int, default=300, help="stage 5: images per alt set")
    parser.add_argument("--alt-seeds", type=int, nargs=2, default=[11, 12])
    parser.add_argument("--stage6-minutes", type=float, default=60.0)
    parser.add_argument("--stage7-minutes", type=float, default=55.0)
    parser.add_argument("--stage8-minutes", type=float, default=20.0)
    parser.add_argument("--stage9-minutes", type=float, default=40.0)
    parser.add_argument("--stage10-minutes", type=float, default=40.0)
    parser.add_argument("--stage11-minutes", type=float, default=55.0)
    parser.add_argument("--stage12-minutes", type=float, default=50.0)
    parser.add_argument("--stage13-minutes", type=float, default=52.0)
    parser.add_argument("--partly-n", type=int, default=150, help="stage 13: images per set")
    parser.add_argument("--partly-seeds", type=int, nargs=2, default=[7070, 7171])
    parser.add_argument("--train-seed", type=int, default=101)
    parser.add_argument("--val-n", type=int, default=30)
    parser.add_argument("--val-seed", type=int, default=202)
    parser.add_argument("--test-n", type=int, default=60)
    parser.add_argument("--test-seed", type=int, default=303)
    parser.add_argument("--tune-n", type=int, default=80, help="images to choose the threshold")
    parser.add_argument("--tune-seed", type=int, default=404)
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "seam_default")
    parser.add_argument("--no-ship", action="store_true", help="do not replace models/weights")
    parser.add_argument("--note", default="", help="free text for the manifest (machine, load)")
    args = parser.parse_args(argv)

    import torch

    from app.config import load_config
    from app.io_utils import atomic_write, write_json
    from models.seam.data import load_dataset, load_datasets
    from models.seam.evaluate import choose_score_threshold, evaluate_segmenter
    from models.seam.export import export_weights
    from models.seam.infer import INFERENCE_DEFAULTS, SeamSegmenter
    from models.seam.train import TrainConfig, train

    torch.set_num_threads(2)
    t0 = time.time()
    root = args.out / "data"
    data = {
        "train": make_set(root / "train", args.train_n, args.train_seed),
        "val": make_set(root / "val", args.val_n, args.val_seed),
    }
    command = "python -m models.seam.train_default " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(args).items()
        if k not in ("out", "no_ship", "note")
    )

    def _stage(
        run: Path, train_set: Path | list[Path], config: Path, minutes: float, init: Path | None
    ) -> None:
        if (run / "model.pt").is_file() and (run / "metrics.json").is_file():
            return
        resume = (run / "checkpoint.pt").is_file()
        train(
            train_set,
            run,
            val=data["val"],
            config=load_config(config, TrainConfig),
            minutes=minutes,
            device=args.device,
            init=None if (init is None or resume) else str(init),
            resume=resume,
            command=command,
        )

    run = args.out / "run"
    _stage(run, data["train"], CONFIG, args.minutes, None)
    stages_run = [{"config": str(CONFIG.relative_to(REPO)), "run": run}]
    if args.stage2_minutes > 0:
        data["train2"] = make_set(root / "train2", args.stage2_train_n, args.train_seed)
        run2 = args.out / "run2"
        _stage(run2, data["train2"], CONFIG_STAGE2, args.stage2_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE2.relative_to(REPO)), "run": run2})
        run = run2
    if args.stage3_minutes > 0:
        data["hard"] = make_set(root / "hard", args.hard_n, args.hard_seed, HARD_MIX)
        sets = [data.get("train2", data["train"]), data["hard"]]
        run3 = args.out / "run3"
        _stage(run3, sets, CONFIG_STAGE3, args.stage3_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE3.relative_to(REPO)), "run": run3})
        run = run3
    if args.stage4_minutes > 0:
        data["hard2"] = make_set(root / "hard2", args.hard2_n, args.hard2_seed, HARD2_MIX)
        sets = [data.get("train2", data["train"]), data["hard2"]]
        if "hard" in data:
            sets.insert(1, data["hard"])
        run4 = args.out / "run4"
        _stage(run4, sets, CONFIG_STAGE4, args.stage4_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE4.relative_to(REPO)), "run": run4})
        run = run4
    alts: list[Path] = []
    if args.stage5_minutes > 0:
        alts = [
            make_set(root / f"alt{k}", args.alt_n, sd, alt=True)
            for k, sd in enumerate(args.alt_seeds)
        ]
        sets = [data.get("train2", data["train"])]
        sets += [data[k] for k in ("hard", "hard2") if k in data] + alts
        run5 = args.out / "run5"
        _stage(run5, sets, CONFIG_STAGE4, args.stage5_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE4.relative_to(REPO)), "run": run5})
        run = run5
    stage6_sets: list[Path] = []
    if args.stage6_minutes > 0:
        stage6_sets = [data.get("train2", data["train"])]
        stage6_sets += ([data["hard"]] if "hard" in data else []) + alts[:1]
        run6 = args.out / "run6"
        _stage(run6, stage6_sets, CONFIG_STAGE6, args.stage6_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE6.relative_to(REPO)), "run": run6})
        run = run6
    restyle_sets: list[Path] = []
    restyle_configs: list[str] = []
    for k, config, minutes in (
        (7, CONFIG_STAGE7, args.stage7_minutes),
        (8, CONFIG_STAGE8, args.stage8_minutes),
        (9, CONFIG_STAGE9, args.stage9_minutes),
        (10, CONFIG_STAGE10, args.stage10_minutes),
        (11, CONFIG_STAGE11, args.stage11_minutes),
        (12, CONFIG_STAGE12, args.stage12_minutes),
    ):
        if minutes > 0:
            restyle_sets = stage6_sets or [data.get("train2", data["train"])]
            restyle_configs.append(str(config.relative_to(REPO)))
            run_k = args.out / f"run{k}"
            _stage(run_k, restyle_sets, config, minutes, run / "model.pt")
            stages_run.append({"config": restyle_configs[-1], "run": run_k})
            run = run_k
    partly_sets: list[Path] = []
    if args.stage13_minutes > 0:
        partly_sets = [
            make_set(root / f"partly{k}", args.partly_n, sd, PARTLY_MIX)
            for k, sd in enumerate(args.partly_seeds)
        ]
        sets = (restyle_sets or [data.get("train2", data["train"])]) + partly_sets
        run13 = args.out / "run13"
        _stage(run13, sets, CONFIG_STAGE13, args.stage13_minutes, run / "model.pt")
        stages_run.append({"config": str(CONFIG_STAGE13.relative_to(REPO)), "run": run13})
        run = run13
    data["test"] = make_set(root / "test", args.test_n, args.test_seed)
    train_info = json.loads((run / "metrics.json").read_text())["train"]
    training_stages = [
        {
            "config": st["config"],
            **{
                k: json.loads((st["run"] / "metrics.json").read_text())["train"][k]
                for k in ("minutes", "images", "steps", "elapsed_s", "device")
            },
        }
        for st in stages_run
    ]
    # The file to ship: the run's weights with this code's inference settings (refined scoring,
    # axis search, operating threshold); every figure below is measured on this very file.
    shipped = args.out / "seam.pt"
    inference = {k: v for k, v in INFERENCE_DEFAULTS.items() if k != "detector_max_side"}
    export_weights(run / "model.pt", shipped, inference=inference)
    # the operating threshold, chosen on a tuning set of its own (not val, not test)
    data["tune"] = make_set(root / "tune", args.tune_n, args.tune_seed)
    tune_sets = [data["tune"]]
    if args.stage5_minutes > 0:  # a model trained on both renderers is tuned on both
        data["tune_alt"] = make_set(root / "tune_alt", 60, ALT_TUNE_SEED, alt=True)
        tune_sets.append(data["tune_alt"])
    choice = choose_score_threshold(
        SeamSegmenter.load(shipped, device=args.device), load_datasets(tune_sets)
    )
    inference["score_threshold"] = choice["threshold"]
    export_weights(run / "model.pt", shipped, inference=inference)
    seg = SeamSegmenter.load(shipped, device=args.device)
    val_metrics = evaluate_segmenter(seg, load_dataset(data["val"]))
    val_metrics["train"] = train_info
    test = evaluate_segmenter(seg, load_dataset(data["test"]), out_dir=args.out / "test_eval")
    data["test_alt"] = make_set(root / "test_alt", 60, ALT_TEST_SEED, alt=True)
    test_alt = evaluate_segmenter(seg, load_dataset(data["test_alt"]))
    stages = stage_table(shipped, data["test"], args.device)
    stages["refine_2_passes"] = {k: test[k] for k in ("segm", "mean_iou", "ms_per_image")}
    manifest = {
        "file": "seam.pt",
        "architecture": val_metrics["train"]["architecture"],
        "command": command,
        "config": str(CONFIG.relative_to(REPO)),
        "training_stages": training_stages,
        "data": {
            "generator": GENERATOR,
            "generator_sha256": sha256(REPO / "datasets" / "synthetic" / "wrist_set.py"),
            "train": {"images": args.train_n, "seed": args.train_seed},
            "train_stage2": {"images": args.stage2_train_n, "seed": args.train_seed},
            "hard_stage3": {"images": args.hard_n, "seed": args.hard_seed, **HARD_MIX},
            "hard_stage4": {"images": args.hard2_n, "seed": args.hard2_seed, **HARD2_MIX},
            "alt_stage5": {
                "generator": ALT_GENERATOR,
                "images": args.alt_n,
                "seeds": list(args.alt_seeds),
            },
            "refiner_stage6": {
                "sets": [str(p.relative_to(args.out)) for p in stage6_sets],
                "config": str(CONFIG_STAGE6.relative_to(REPO)),
            },
            "refiner_stages_7_12": {
                "sets": [str(p.relative_to(args.out)) for p in restyle_sets],
                "configs": restyle_configs,
            },
            "partly_cleaned_stage13": {
                "images": args.partly_n,
                "seeds": list(args.partly_seeds),
                **PARTLY_MIX,
                "sets": [str(p.relative_to(args.out)) for p in partly_sets],
            },
            "val": {"images": args.val_n, "seed": args.val_seed},
            "test": {"images": args.test_n, "seed": args.test_seed},
        },
        "minutes": args.minutes
        + args.stage2_minutes
        + args.stage3_minutes
        + args.stage4_minutes
        + args.stage5_minutes
        + args.stage6_minutes
        + args.stage7_minutes
        + args.stage8_minutes
        + args.stage9_minutes
        + args.stage10_minutes
        + args.stage11_minutes
        + args.stage12_minutes
        + args.stage13_minutes,
        "device": val_metrics["train"]["device"],
        "steps": {
            k: sum(int(st["steps"][k]) for st in training_stages) for k in ("detector", "refiner")
        },
        "metrics": {
            "test": {
                k: test[k]
                for k in (
                    "images",
                    "segm",
                    "mean_iou",
                    "false_positive_images",
                    "negatives",
                    "missed_seams",
                    "ms_per_image",
                )
            },
            "val": {
                k: val_metrics[k] for k in ("images", "segm", "mean_iou", "false_positive_images")
            },
            # the second renderer's images (seen in stage 5, so not zero-shot when it ran)
            "test_alt_renderer": {
                k: test_alt[k]
                for k in ("images", "segm", "mean_iou", "false_positive_images", "missed_seams")
            },
            "stages_on_test": stages,
        },
        "score_threshold": seg.score_threshold,
        "operating_point": {"set": {"images": args.tune_n, "seed": args.tune_seed}, **choice},
        "wall_minutes_total_this_invocation": round((time.time() - t0) / 60, 1),
        "notes": args.note,
    }
    if not args.no_ship:

        def _copy(tmp: Path) -> None:
            shutil.copyfile(shipped, tmp)
            os.chmod(tmp, 0o644)

        atomic_write(WEIGHTS, _copy)
        manifest["sha256"] = sha256(WEIGHTS)
        manifest["bytes"] = WEIGHTS.stat().st_size
        write_json(MANIFEST, manifest)
    write_json(args.out / "manifest.json", manifest)
    print(json.dumps(manifest["metrics"]["test"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
