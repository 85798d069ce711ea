#!/usr/bin/env python3
"""Write Ultralytics' own detections for a few images as JSON, so the Rust
detector's test can check it reproduces them (letterbox, decode, NMS).

Example::

    .venv/bin/python tools/training/reference_detections.py \\
        --model models/detector/yolov8n-food.onnx \\
        --out vision-host/tests/data/reference_detections.json \\
        vision-host/tests/data/heldout_000000.png
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    """Predict with conf 0.25 / IoU 0.45 and write boxes per image."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--conf", type=float, default=0.25)
    p.add_argument("--iou", type=float, default=0.45)
    p.add_argument("images", nargs="+", type=Path)
    args = p.parse_args(argv)
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "False")
    from ultralytics import YOLO  # noqa: PLC0415

    model = YOLO(str(args.model), task="detect")
    out = {"model": args.model.name, "conf": args.conf, "iou": args.iou, "images": {}}
    for img in args.images:
        res = model.predict(str(img), conf=args.conf, iou=args.iou, verbose=False)[0]
        out["images"][img.name] = [
            {"class_id": int(c), "confidence": round(float(f), 5), "bbox": [round(float(v), 3) for v in b]}
            for b, c, f in zip(res.boxes.xyxy.numpy(), res.boxes.cls.numpy(), res.boxes.conf.numpy())
        ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
