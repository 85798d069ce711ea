#!/usr/bin/env python3
"""Train the food detector on labelled photographs together with rendered
scenes, in one command: merge, train, export, and write the run's summary.

The photographs are a YOLO data set in Roboflow's layout (``data.yaml``
naming the classes, ``{train,valid,val}/images`` and ``.../labels``) or
Ultralytics' (``images/{train,val}``, ``labels/{train,val}``). Classes are
matched to ours by name, case-insensitively (``apple``, ``cucumber``,
``carrot``; plurals too); boxes of every other class are dropped, so
those images teach the detector what is *not* food of ours (oranges,
tomatoes, limes: the red and orange blobs a colour-led detector calls
apple or carrot). The rendered set (``make_dataset`` output)
keeps every food the photographs lack. The test split, when there is one,
is never read here: ``robochop bench vision-real`` measures on it.

The merged set is a folder of links and rewritten label files under
``OUT/data``; nothing in the inputs is changed.

Example (what ``tools/scripts/finetune-detector`` runs)::

    .venv/bin/python tools/training/finetune_detector.py \\
        --photos photos/ --renders data/renders_s2 --out data/runs/finetune \\
        --epochs 10 --time-hours 1.0 --export data/runs/finetune/detector.onnx
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import train_detector

#: Our classes, in the ids the vision host and the rendered sets use.
CLASSES = ("apple", "cucumber", "carrot")
IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"}


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line options; everything after them goes to train_detector."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--photos", required=True, type=Path, help="labelled photographs (data.yaml + splits)")
    p.add_argument(
        "--renders",
        type=Path,
        action="append",
        default=[],
        help="a make_dataset folder to train on as well (repeat for several: plain and --randomise sets)",
    )
    p.add_argument("--out", required=True, type=Path, help="run folder (created)")
    p.add_argument(
        "--negatives-per-positive",
        type=float,
        default=1.0,
        help="photos without any of our foods kept per photo with one (all: -1)",
    )
    p.add_argument(
        "--renders-weight",
        type=int,
        default=1,
        help="times the rendered training images are listed (weights them against the photos)",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the negative sample and the training")
    p.add_argument("--merge-only", action="store_true", help="write the merged set and its data.yaml, then stop")
    args, rest = p.parse_known_args(argv)
    args.train_args = rest
    return args


def class_names(data_yaml: Path) -> list[str]:
    """The class names of a YOLO data.yaml, as a list in id order."""
    import yaml  # noqa: PLC0415 (ultralytics brings PyYAML)

    doc = yaml.safe_load(data_yaml.read_text())
    names = doc.get("names") if isinstance(doc, dict) else None
    if isinstance(names, dict):
        return [str(names[k]) for k in sorted(names, key=int)]
    if isinstance(names, list):
        return [str(n) for n in names]
    raise SystemExit(f"{data_yaml}: no class names (`names:`) found")


def our_id(name: str) -> int | None:
    """Our class id for a data set's class name, or None for other things."""
    key = re.sub(r"[^a-z]", "", name.lower())
    for i, ours in enumerate(CLASSES):
        if key in (ours, ours + "s"):
            return i
    return None


def split_dirs(photos: Path, names: tuple[str, ...]) -> list[tuple[str, Path, Path]]:
    """The first split among `names` that exists, as (name, images folder,
    labels folder), in Roboflow's layout (`<split>/images`) or
    Ultralytics' (`images/<split>`); an empty list when none does."""
    for n in names:
        layouts = (
            (photos / n / "images", photos / n / "labels"),
            (photos / "images" / n, photos / "labels" / n),
        )
        for images, labels in layouts:
            if images.is_dir():
                return [(n, images, labels)]
    return []


def label_lines(label: Path, mapping: dict[int, int]) -> list[str]:
    """The rows of a YOLO label file whose class is ours, in our ids; a row
    that is not `class cx cy w h` is an error naming the file and line."""
    lines = []
    if not label.exists():
        return lines
    for number, row in enumerate(label.read_text().splitlines(), start=1):
        parts = row.split()
        if not parts:
            continue
        try:
            if len(parts) != 5:
                raise ValueError(f"{len(parts)} fields")
            cls = int(float(parts[0]))
            for x in parts[1:]:
                float(x)
        except ValueError as e:
            raise SystemExit(f"{label}:{number}: not a YOLO box `class cx cy w h` ({e})") from None
        ours = mapping.get(cls)
        if ours is not None:
            lines.append(" ".join([str(ours), *parts[1:]]))
    return lines


def merge_split(split: tuple[str, Path, Path], mapping: dict[int, int], dest: Path, args, rng) -> dict[str, int]:
    """Links the images of one split (name, images, labels) into `dest`
    with labels in our ids; keeps a sample of the photos without any of
    our foods."""
    name, images, labels = split
    (dest / "images").mkdir(parents=True, exist_ok=True)
    (dest / "labels").mkdir(parents=True, exist_ok=True)
    positives, negatives = [], []
    for image in sorted(images.iterdir()):
        if image.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        lines = label_lines(labels / (image.stem + ".txt"), mapping)
        (positives if lines else negatives).append((image, lines))
    if args.negatives_per_positive >= 0:
        keep = int(round(args.negatives_per_positive * max(len(positives), 1)))
        rng.shuffle(negatives)
        negatives = negatives[:keep]
    boxes = 0
    for index, (image, lines) in enumerate(positives + negatives):
        # Short, safe names: Roboflow names carry spaces and brackets.
        stem = f"{name}_{index:06d}"
        link = dest / "images" / (stem + image.suffix.lower())
        if link.exists() or link.is_symlink():
            link.unlink()
        link.symlink_to(image.resolve())
        (dest / "labels" / (stem + ".txt")).write_text("".join(line + "\n" for line in lines))
        boxes += len(lines)
    return {"with_food": len(positives), "without_food": len(negatives), "boxes": boxes}


def main(argv: list[str]) -> int:
    """Merge, then train through train_detector; returns the exit code."""
    import random  # noqa: PLC0415

    args = parse_args(argv)
    data_yaml = args.photos / "data.yaml"
    if not data_yaml.is_file():
        raise SystemExit(f"{args.photos}: no data.yaml (a YOLO data set names its classes there)")
    names = class_names(data_yaml)
    mapping = {i: our_id(n) for i, n in enumerate(names) if our_id(n) is not None}
    if not mapping:
        raise SystemExit(f"{data_yaml}: none of the classes {names} is one of ours {list(CLASSES)}")
    rng = random.Random(args.seed)
    data = args.out / "data"
    report = {"classes": {names[i]: CLASSES[o] for i, o in mapping.items()}, "splits": {}}
    train_dirs, val_dirs = [], []
    for role, candidates, dirs in (("train", ("train",), train_dirs), ("val", ("valid", "val"), val_dirs)):
        for split in split_dirs(args.photos, candidates):
            report["splits"][role] = merge_split(split, mapping, data / role, args, rng)
            dirs.append((data / role / "images").resolve())
    if not train_dirs:
        raise SystemExit(f"{args.photos}: no train/images (or images/train) folder")
    for renders in args.renders:
        for role, dirs in (("train", train_dirs), ("val", val_dirs)):
            images = renders / "images" / role
            if images.is_dir():
                dirs.extend([images.resolve()] * (max(args.renders_weight, 1) if role == "train" else 1))
    if not val_dirs:
        val_dirs = train_dirs[:1]
    merged = args.out / "data.yaml"
    merged.write_text(
        "path: /\n"
        f"train: {json.dumps([str(d) for d in train_dirs])}\n"
        f"val: {json.dumps([str(d) for d in val_dirs])}\n"
        f"nc: {len(CLASSES)}\n"
        "names: {" + ", ".join(f"{i}: {n}" for i, n in enumerate(CLASSES)) + "}\n"
    )
    (args.out / "merge.json").write_text(json.dumps(report, indent=2))
    print(f"finetune_detector: merged {json.dumps(report)}", file=sys.stderr)
    if args.merge_only:
        return 0
    train_argv = ["--data", str(merged), "--out", str(args.out), "--seed", str(args.seed), *args.train_args]
    return train_detector.main(train_argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
