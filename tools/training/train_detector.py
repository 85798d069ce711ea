#!/usr/bin/env python3
"""Train the shipped YOLOv8n food detector on a rendered RoboChop data set.

Trains from the architecture file ``yolov8n.yaml`` (random initialisation,
no pretrained weights), on the CPU, fully offline, then exports a fixed-size
ONNX model in Ultralytics' layout (input ``images`` [1,3,S,S], output
``output0`` [1,4+nc,N], metadata ``names``) that ``robochop-vision`` loads.

Nothing is downloaded: ``YOLO_OFFLINE=1`` and ``YOLO_AUTOINSTALL=False``
are set, AMP is off (its check fetches a checkpoint), plots are off, and a
local font (matplotlib's DejaVu Sans) is placed as ``Arial.ttf`` in the
private ``YOLO_CONFIG_DIR`` so the dataset check never looks for one online.
Run it under ``unshare -n`` (no network at all) to prove it.

Example (the shipped model, see models/detector/MODEL.md)::

    .venv/bin/python tools/training/train_detector.py \\
        --data data/train_s1/data.yaml --out runs/detector \\
        --imgsz 320 --epochs 10 --seed 1 --export models/detector/yolov8n-food.onnx

Fine-tuning on your own photos: label them in YOLO format with the same
class ids (0 apple, 1 cucumber, 2 carrot), list both folders in one
data.yaml (``train: [/path/rendered/images/train, /path/photos/images/train]``)
and pass ``--weights runs/detector/train/weights/last.pt`` to start from
the shipped weights instead of the yaml.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, type=Path, help="ultralytics data.yaml")
    p.add_argument("--out", required=True, type=Path, help="run folder (created)")
    p.add_argument("--model", default="yolov8n.yaml", help="architecture yaml (default yolov8n.yaml)")
    p.add_argument("--weights", type=Path, default=None, help="start from these .pt weights (fine-tuning)")
    p.add_argument("--imgsz", type=int, default=320, help="square training and export size")
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--close-mosaic", type=int, default=2, help="last epochs without mosaic")
    p.add_argument("--warmup-epochs", type=float, default=1.0)
    p.add_argument(
        "--time-hours",
        type=float,
        default=None,
        help="wall-clock cap; ultralytics then refits the epoch count after the first epoch (the log records it)",
    )
    p.add_argument("--fraction", type=float, default=1.0, help="share of the training images used")
    p.add_argument(
        "--optimizer",
        default="auto",
        help="ultralytics optimizer (auto picks AdamW for short runs and ignores --lr0; use SGD to fine-tune gently)",
    )
    p.add_argument("--lr0", type=float, default=0.01, help="initial learning rate (not used with --optimizer auto)")
    p.add_argument("--opset", type=int, default=17)
    p.add_argument("--export", type=Path, default=None, help="write the ONNX model here")
    p.add_argument("--log", type=Path, default=None, help="progress log (default OUT/train.log)")
    return p.parse_args(argv)


def offline_environment(config_dir: Path) -> None:
    """Make ultralytics work without a network before it is imported."""
    config_dir.mkdir(parents=True, exist_ok=True)
    os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "False"
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib  # noqa: PLC0415 (after the environment is set)

    font = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    for name in ("Arial.ttf", "Arial.Unicode.ttf"):
        target = config_dir / name
        if not target.exists() and font.exists():
            shutil.copyfile(font, target)


class Log:
    """Appends timestamped lines to a file and echoes them to stderr."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.t0 = time.time()

    def __call__(self, msg: str) -> None:
        line = f"[{time.time() - self.t0:8.1f} s] {msg}"
        with self.path.open("a") as f:
            f.write(line + "\n")
        print(line, file=sys.stderr, flush=True)


def main(argv: list[str]) -> int:
    """Train, validate and (optionally) export; returns the exit code."""
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    log = Log(args.log or args.out / "train.log")
    offline_environment(args.out / "yolo-config")

    import torch  # noqa: PLC0415
    from ultralytics import YOLO, settings  # noqa: PLC0415

    settings.update({"sync": False})
    threads = max(1, os.cpu_count() or 1)
    torch.set_num_threads(threads)
    # Ultralytics resets torch to cpu_count - 1 threads when it picks the CPU
    # (one thread on a 2-core machine, half its speed); keep them all.
    import ultralytics.utils.torch_utils as torch_utils  # noqa: PLC0415

    torch_utils.NUM_THREADS = threads
    log(f"args: {json.dumps({k: str(v) for k, v in vars(args).items()})}")
    log(f"torch {torch.__version__}, threads {torch.get_num_threads()}")

    model = YOLO(str(args.weights) if args.weights else args.model)

    def on_epoch_end(trainer) -> None:
        loss = trainer.tloss.tolist() if hasattr(trainer.tloss, "tolist") else trainer.tloss
        log(f"epoch {trainer.epoch + 1}/{trainer.epochs} loss(box, cls, dfl) {loss}")

    model.add_callback("on_train_epoch_end", on_epoch_end)
    t0 = time.time()
    model.train(
        data=str(args.data),
        epochs=args.epochs,
        imgsz=args.imgsz,
        batch=args.batch,
        workers=args.workers,
        device="cpu",
        seed=args.seed,
        deterministic=True,
        # Fine-tuning starts from --weights; a fresh run from the yaml has none.
        pretrained=str(args.weights) if args.weights else False,
        amp=False,
        plots=False,
        val=False,  # validates after the last epoch only (saves CPU time)
        cache="ram",
        close_mosaic=args.close_mosaic,
        warmup_epochs=args.warmup_epochs,
        **({"time": args.time_hours} if args.time_hours else {}),
        fraction=args.fraction,
        optimizer=args.optimizer,
        lr0=args.lr0,
        flipud=0.5,  # a top-down camera: up-down is as valid as left-right
        project=str(args.out.resolve()),
        name="train",
        exist_ok=True,
        verbose=False,
    )
    train_s = time.time() - t0
    log(f"training took {train_s:.0f} s")
    metrics = model.metrics
    names = model.names
    per_class = {}
    if metrics is not None:
        for i, ap50 in zip(metrics.ap_class_index, metrics.box.ap50):
            per_class[names[int(i)]] = round(float(ap50), 4)
        log(f"validation (training seed's val split) mAP50 {metrics.box.map50:.4f} per class {per_class}")

    if args.export:
        t1 = time.time()
        path = model.export(format="onnx", imgsz=args.imgsz, opset=args.opset, simplify=False, dynamic=False)
        args.export.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, args.export)
        log(f"exported {args.export} ({args.export.stat().st_size / 1e6:.1f} MB) in {time.time() - t1:.0f} s")
    summary = {"train_seconds": round(train_s), "val_map50_per_class": per_class, "args": vars(args)}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
