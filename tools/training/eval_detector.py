#!/usr/bin/env python3
"""Measure a YOLO ONNX detector on a rendered held-out set: AP50 per food,
split into whole pieces and cut pieces.

The held-out set comes from ``make_dataset --no-augment --val-fraction 1.0``
with a seed never used for training; its ``meta/`` files say which piece is
whole (fraction 1.0) and which is cut. Detections come from Ultralytics'
predictor on the exported ONNX file (the file the Rust side loads), at
conf 0.001 as for mAP. AP50 is the area under the 101-point interpolated
precision-recall curve at IoU 0.5 (COCO / Ultralytics style). For the
whole-only (cut-only) figure, detections matched to a cut (whole) piece of
the same food are ignored rather than counted as false positives.

Example::

    .venv/bin/python tools/training/eval_detector.py \\
        --model models/detector/yolov8n-food.onnx \\
        --data data/heldout_s9001 --out models/detector/heldout_metrics.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, type=Path, help="ONNX detector")
    p.add_argument("--data", required=True, type=Path, help="data set folder (make_dataset output)")
    p.add_argument("--split", default="val")
    p.add_argument("--imgsz", type=int, default=None, help="model input size (default: from the model)")
    p.add_argument("--conf", type=float, default=0.001)
    p.add_argument("--iou", type=float, default=0.45, help="NMS IoU")
    p.add_argument("--out", type=Path, default=None, help="write the metrics as JSON here")
    return p.parse_args(argv)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of every box in a (N,4) with every box in b (M,4), xyxy."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda r: (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])  # noqa: E731
    return inter / (area(a)[:, None] + area(b)[None, :] - inter + 1e-12)


def ap101(tp: np.ndarray, conf: np.ndarray, n_gt: int) -> float:
    """101-point interpolated AP from per-detection TP flags and scores."""
    if n_gt == 0:
        return float("nan")
    if tp.sum() == 0:  # no true positive: nothing to interpolate from
        return 0.0
    order = np.argsort(-conf, kind="stable")
    tp = tp[order]
    ctp = np.cumsum(tp)
    cfp = np.cumsum(1 - tp)
    recall = ctp / n_gt
    precision = ctp / np.maximum(ctp + cfp, 1e-12)
    mrec = np.concatenate(([0.0], recall, [1.0]))
    mpre = np.concatenate(([1.0], precision, [0.0]))
    mpre = np.flip(np.maximum.accumulate(np.flip(mpre)))
    x = np.linspace(0, 1, 101)
    return float(np.trapezoid(np.interp(x, mrec, mpre), x))


def load_truth(data: Path, split: str, stem: str, w: int, h: int):
    """Ground-truth boxes (xyxy px), classes and whole/cut flags of one image."""
    rows = [l.split() for l in (data / "labels" / split / f"{stem}.txt").read_text().splitlines() if l.strip()]
    masks = [l.split() for l in (data / "masks" / split / f"{stem}.txt").read_text().splitlines() if l.strip()]
    meta_path = data / "meta" / split / f"{stem}.txt"
    fraction = {}
    if meta_path.exists():
        for l in meta_path.read_text().splitlines():
            if l.strip():
                inst, _cls, frac = l.split()
                fraction[int(inst)] = float(frac)
    boxes, classes, whole = [], [], []
    for r, m in zip(rows, masks):
        c, cx, cy, bw, bh = int(r[0]), *map(float, r[1:5])
        boxes.append([(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h])
        classes.append(c)
        whole.append(fraction.get(int(m[0]), 1.0) >= 0.999)
    return np.array(boxes).reshape(-1, 4), np.array(classes, dtype=int), np.array(whole, dtype=bool)


# What the Rust side reads (vision-host/src/image_file.rs): photos are JPEG more often than not.
IMAGE_EXTENSIONS = {".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff"}


def main(argv: list[str]) -> int:
    """Run the model over the split and print / write AP50 per food and group."""
    args = parse_args(argv)
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "False")
    from ultralytics import YOLO  # noqa: PLC0415

    model = YOLO(str(args.model), task="detect")
    images = sorted(
        p for p in (args.data / "images" / args.split).iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS
    )
    if not images:
        print(f"no images under {args.data / 'images' / args.split}", file=sys.stderr)
        return 2
    records = []  # per image: (pred boxes, pred cls, pred conf, gt boxes, gt cls, gt whole)
    t0 = time.time()
    names = None
    for i in range(0, len(images), 16):
        batch = [str(p) for p in images[i : i + 16]]
        kw = {"imgsz": args.imgsz} if args.imgsz else {}
        for path, res in zip(batch, model.predict(batch, conf=args.conf, iou=args.iou, verbose=False, **kw)):
            names = res.names
            h, w = res.orig_shape
            gt = load_truth(args.data, args.split, Path(path).stem, w, h)
            b = res.boxes
            records.append((b.xyxy.numpy(), b.cls.numpy().astype(int), b.conf.numpy(), *gt))
    elapsed = time.time() - t0

    def ap_for(cls: int, group: str) -> tuple[float, int]:
        tps, confs, n_gt = [], [], 0
        for pb, pc, pf, gb, gc, gw in records:
            gsel = gc == cls
            target = gsel & (gw if group == "whole" else ~gw if group == "cut" else np.ones_like(gw))
            ignore = gsel & ~target
            n_gt += int(target.sum())
            psel = np.where(pc == cls)[0]
            psel = psel[np.argsort(-pf[psel], kind="stable")]
            ious = iou_matrix(pb[psel], gb)
            used = np.zeros(len(gb), dtype=bool)
            for k, j in enumerate(psel):
                cand = np.where(gsel & ~used & (ious[k] >= 0.5))[0]
                if len(cand) == 0:
                    tps.append(0)
                    confs.append(pf[j])
                    continue
                best = cand[np.argmax(ious[k][cand])]
                used[best] = True
                if target[best]:
                    tps.append(1)
                    confs.append(pf[j])
                # matched an ignored piece: neither TP nor FP
        return ap101(np.array(tps, dtype=float), np.array(confs, dtype=float), n_gt), n_gt

    metrics = {"model": str(args.model), "data": str(args.data), "images": len(images), "seconds": round(elapsed, 1)}
    table = {}
    for cls in sorted(names):
        row = {}
        for group in ("all", "whole", "cut"):
            ap, n = ap_for(cls, group)
            row[group] = {"ap50": round(ap, 4), "boxes": n}
        table[names[cls]] = row
    metrics["ap50"] = table
    metrics["map50_all"] = round(float(np.nanmean([r["all"]["ap50"] for r in table.values()])), 4)
    print(json.dumps(metrics, indent=2))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(metrics, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
