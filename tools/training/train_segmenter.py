#!/usr/bin/env python3
"""Train the shipped promptable segmenter ("robochop-promptseg") with SAM's ONNX interface.

A small model trained from scratch on the plant's rendered instance masks
(``robochop dataset`` / ``make_dataset``: ``images/`` plus 16-bit
``masks/``), exported as two ONNX files with the names and semantics of
segment-anything's export (``scripts/export_onnx_model.py``) and
samexporter's encoder, so vision-host runs its ``paper`` and ``fast`` modes
on it today and a real SAM / MobileSAM / EfficientSAM export replaces it by
configuration:

* ``encoder.onnx``: ``input_image`` [1,3,S,S] (RGB, longest side resized to
  S, SAM mean/std, padded bottom/right) -> ``image_embeddings`` [1,C,S/4,S/4].
* ``decoder.onnx``: ``image_embeddings``, ``point_coords`` [1,N,2] (in the
  resized frame), ``point_labels`` [1,N] (1 fg, 0 bg, 2/3 box corners, -1
  padding), ``mask_input`` [1,1,4h/...], ``has_mask_input`` [1],
  ``orig_im_size`` [2] -> ``masks`` [1,1,H,W] (logits, threshold 0),
  ``iou_predictions`` [1,1], ``low_res_masks`` [1,1,2h,2w].
* ``decoder-edgesam.onnx``: the same weights in EdgeSAM's decoder layout
  (inputs ``image_embeddings``, ``point_coords``, ``point_labels``; outputs
  ``scores``, low-res ``masks``), so the EdgeSAM code path is exercised.

Architecture (why it is small and fast): a U-Net-style CNN encoder gives
stride-4 embeddings; the decoder turns the prompt into maps (relative
coordinates to the box or point centre, a soft box mask, Gaussian blobs at
foreground/background points) and into the weights of a tiny per-pixel MLP
(dynamic filters, as in CondInst), so one decode costs a few MFLOP and the
automatic mask generator's thousand point prompts per crop stay affordable.
The model outputs one mask per prompt (like SAM's export with
``return_single_mask``). ``mask_input`` is accepted and gated by
``has_mask_input`` as SAM does, but the model was trained without mask
prompts (its weight starts at zero and receives no gradient), so it has no
effect: said in models/segmenter/MODEL.md.

Example (the shipped model)::

    unshare -n nice -n 19 .venv/bin/python tools/training/train_segmenter.py \\
        --data data/train_s1 --out data/runs/segmenter --epochs 6 --seed 1 \\
        --export-dir models/segmenter
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image

PIXEL_MEAN = (123.675, 116.28, 103.53)
PIXEL_STD = (58.395, 57.12, 57.375)
STRIDE = 4


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, type=Path, nargs="+",
                   help="rendered data set folders (images/ and masks/), one or more: for example the plain "
                        "renders and the domain-randomised ones (make_dataset --randomise)")
    p.add_argument("--out", required=True, type=Path, help="run folder (created): log, checkpoint")
    p.add_argument("--export-dir", type=Path, default=None, help="write the ONNX files here")
    p.add_argument("--encoder-size", type=int, default=640, help="S: longest image side at the encoder")
    p.add_argument("--embed-dim", type=int, default=16, help="C: embedding channels")
    p.add_argument("--crop", type=int, default=256, help="training crop side, pixels at encoder scale")
    p.add_argument("--max-zoom", type=float, default=4.5, help="largest crop magnification in training")
    p.add_argument("--epochs", type=float, default=6.0)
    p.add_argument("--batch", type=int, default=8, help="crops per step")
    p.add_argument("--prompts", type=int, default=6, help="prompts per crop")
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--limit", type=int, default=0, help="use only this many training images (0 = all)")
    p.add_argument("--colour-jitter", type=float, default=0.0,
                   help="share of crops whose colours are scrambled (channels swapped, partly grey, "
                        "brightness and contrast), so outlines must be learnt from more than colour")
    p.add_argument("--time-minutes", type=float, default=0.0, help="stop after this wall-clock budget (0 = none)")
    p.add_argument("--opset", type=int, default=17)
    return p.parse_args(argv)


# ----------------------------------------------------------------------------- model


def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """3x3 convolution, batch norm, ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class Residual(nn.Module):
    """Two 3x3 convolutions with a skip connection."""

    def __init__(self, ch: int, dilation: int = 1) -> None:
        super().__init__()
        self.a = nn.Sequential(
            nn.Conv2d(ch, ch, 3, 1, dilation, dilation=dilation, bias=False), nn.BatchNorm2d(ch), nn.ReLU(inplace=True)
        )
        self.b = nn.Sequential(nn.Conv2d(ch, ch, 3, 1, 1, bias=False), nn.BatchNorm2d(ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.b(self.a(x)))


class Encoder(nn.Module):
    """Normalised image [B,3,S,S] -> embeddings [B,C,S/4,S/4]."""

    def __init__(self, embed_dim: int) -> None:
        super().__init__()
        self.stem = conv_bn(3, 16, 2)  # /2
        self.down4 = nn.Sequential(conv_bn(16, 24, 2), Residual(24))  # /4
        self.down8 = nn.Sequential(conv_bn(24, 40, 2), Residual(40))  # /8
        self.down16 = nn.Sequential(conv_bn(40, 64, 2), Residual(64), Residual(64, dilation=2))  # /16
        self.lat8 = nn.Conv2d(40, 64, 1)
        self.fuse8 = conv_bn(64, 40)
        self.lat4 = nn.Conv2d(24, 40, 1)
        self.fuse4 = conv_bn(40, 32)
        self.head = nn.Conv2d(32, embed_dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f4 = self.down4(self.stem(x))
        f8 = self.down8(f4)
        f16 = self.down16(f8)
        u8 = self.fuse8(F.interpolate(f16, scale_factor=2.0, mode="bilinear", align_corners=False) + self.lat8(f8))
        u4 = self.fuse4(F.interpolate(u8, scale_factor=2.0, mode="bilinear", align_corners=False) + self.lat4(f4))
        return self.head(u4)


HIDDEN = 8
N_MAPS = 6  # relx, rely, box-inside, fg blob, bg blob, mask input


class PromptDecoder(nn.Module):
    """Embeddings + point prompts -> low-res mask logits at stride 4 and a predicted IoU.

    Works on a batch of P prompts, each with its own embedding map, so
    training decodes many prompts at once; the export uses P = 1.
    """

    def __init__(self, embed_dim: int, encoder_size: int) -> None:
        super().__init__()
        self.c = embed_dim
        self.s = float(encoder_size)
        cin = embed_dim + N_MAPS
        self.shapes = [(HIDDEN, cin), (HIDDEN, HIDDEN), (1, HIDDEN)]
        n_params = sum(o * i + o for o, i in self.shapes)
        self.controller = nn.Sequential(nn.Linear(embed_dim + 4, 96), nn.ReLU(inplace=True), nn.Linear(96, n_params))
        self.iou_head = nn.Sequential(nn.Linear(embed_dim + 4 + 3, 64), nn.ReLU(inplace=True), nn.Linear(64, 1))
        # mask_input gate: starts at zero; trained without mask prompts it stays zero.
        self.mask_input_weight = nn.Parameter(torch.zeros(1))

    def prompt_maps(self, emb: torch.Tensor, coords: torch.Tensor, labels: torch.Tensor):
        """Prompt maps [P,5,h,w] and the controller's input [P,C+4]."""
        p, _, h, w = emb.shape
        dev = emb.device
        ys = (torch.arange(h, device=dev, dtype=torch.float32) + 0.5) * STRIDE
        xs = (torch.arange(w, device=dev, dtype=torch.float32) + 0.5) * STRIDE
        gy = ys.view(1, h, 1).expand(1, h, w)
        gx = xs.view(1, 1, w).expand(1, h, w)

        fg = (labels == 1).float()
        bg = (labels == 0).float()
        tl = (labels == 2).float()
        br = (labels == 3).float()
        n_fg = fg.sum(1)
        n_bg = bg.sum(1)
        n_tl = tl.sum(1)
        has_box = (n_tl > 0).float()

        def mean_of(mask: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
            return (coords * mask.unsqueeze(-1)).sum(1) / torch.clamp(count, min=1.0).unsqueeze(-1)

        tl_xy = mean_of(tl, n_tl)
        br_xy = mean_of(br, br.sum(1))
        fg_xy = mean_of(fg, n_fg)
        hb = has_box.unsqueeze(-1)
        centre = hb * (tl_xy + br_xy) * 0.5 + (1.0 - hb) * fg_xy
        half = hb * torch.clamp((br_xy - tl_xy) * 0.5, min=4.0) + (1.0 - hb) * 24.0  # pixels at encoder scale

        cx = centre[:, 0].view(p, 1, 1)
        cy = centre[:, 1].view(p, 1, 1)
        sx = half[:, 0].view(p, 1, 1)
        sy = half[:, 1].view(p, 1, 1)
        relx = (gx - cx) / sx
        rely = (gy - cy) / sy
        inside = torch.minimum(
            torch.minimum(gx - tl_xy[:, 0].view(p, 1, 1), br_xy[:, 0].view(p, 1, 1) - gx),
            torch.minimum(gy - tl_xy[:, 1].view(p, 1, 1), br_xy[:, 1].view(p, 1, 1) - gy),
        )
        box_map = torch.sigmoid(inside / 2.0) * has_box.view(p, 1, 1)

        # Gaussian blobs at the points (sigma 8 px), the largest over the points of each kind.
        dx = gx.view(1, 1, h, w) - coords[:, :, 0].view(p, -1, 1, 1)
        dy = gy.view(1, 1, h, w) - coords[:, :, 1].view(p, -1, 1, 1)
        blob = torch.exp(-(dx * dx + dy * dy) / (2.0 * 8.0 * 8.0))
        fg_map = (blob * fg.view(p, -1, 1, 1)).amax(1)
        bg_map = (blob * bg.view(p, -1, 1, 1)).amax(1)

        maps = torch.stack([relx, rely, box_map, fg_map, bg_map], 1)
        weight = torch.exp(-(relx * relx + rely * rely) / (2.0 * 0.3 * 0.3)).unsqueeze(1)
        pooled = (emb * weight).sum((2, 3)) / torch.clamp(weight.sum((2, 3)), min=1e-6)
        size = torch.log(torch.clamp(half, min=1.0) / self.s)
        ctrl_in = torch.cat([pooled, size, has_box.unsqueeze(-1), (n_bg > 0).float().unsqueeze(-1)], 1)
        return maps, ctrl_in

    def forward(self, emb, coords, labels, mask_input, has_mask_input):
        """Logits [P,1,h,w] and predicted IoU [P,1]."""
        p, c, h, w = emb.shape
        maps, ctrl_in = self.prompt_maps(emb, coords, labels)
        mask_map = F.interpolate(mask_input, size=(h, w), mode="bilinear", align_corners=False)
        mask_map = mask_map * has_mask_input.view(-1, 1, 1, 1) * self.mask_input_weight
        x = torch.cat([emb, maps, mask_map], 1).reshape(p, c + N_MAPS, h * w)
        params = self.controller(ctrl_in)
        offset = 0
        for k, (o, i) in enumerate(self.shapes):
            wgt = params[:, offset : offset + o * i].reshape(p, o, i)
            offset += o * i
            bias = params[:, offset : offset + o].reshape(p, o, 1)
            offset += o
            x = torch.bmm(wgt, x) + bias
            if k + 1 < len(self.shapes):
                x = F.relu(x)
        logits = x.reshape(p, 1, h, w)
        prob = torch.sigmoid(logits)
        area = prob.mean((1, 2, 3)).unsqueeze(-1)
        confident = ((logits.abs() > 2.0).float() * prob).sum((1, 2, 3)) / torch.clamp(prob.sum((1, 2, 3)), min=1e-3)
        unsure = ((logits.abs() < 1.0).float()).mean((1, 2, 3))
        stats = torch.cat([area * 100.0, confident.unsqueeze(-1), unsure.unsqueeze(-1) * 100.0], 1)
        iou = torch.sigmoid(self.iou_head(torch.cat([ctrl_in, stats], 1)))
        return logits, iou


class SamDecoderExport(nn.Module):
    """SAM's decoder interface around the trained decoder (batch 1, one mask)."""

    def __init__(self, decoder: PromptDecoder, encoder_size: int) -> None:
        super().__init__()
        self.decoder = decoder
        self.s = encoder_size

    def forward(self, image_embeddings, point_coords, point_labels, mask_input, has_mask_input, orig_im_size):
        logits, iou = self.decoder(image_embeddings, point_coords, point_labels, mask_input, has_mask_input)
        h, w = logits.shape[2], logits.shape[3]
        low_res = F.interpolate(logits, size=(2 * h, 2 * w), mode="bilinear", align_corners=False)
        # As SAM's mask_postprocessing: to S x S, crop the unpadded part, then to the original size.
        full = F.interpolate(logits, size=(self.s, self.s), mode="bilinear", align_corners=False)
        orig = orig_im_size.to(torch.int64)
        oh, ow = orig[0], orig[1]
        scale = float(self.s) / torch.maximum(oh, ow).to(torch.float32)
        rh = torch.floor(oh.to(torch.float32) * scale + 0.5).to(torch.int64)
        rw = torch.floor(ow.to(torch.float32) * scale + 0.5).to(torch.int64)
        full = full[:, :, :rh, :rw]
        masks = F.interpolate(full, size=(oh, ow), mode="bilinear", align_corners=False)
        return masks, iou, low_res


class EdgeSamDecoderExport(nn.Module):
    """EdgeSAM's decoder interface: three inputs, `scores` and low-res `masks`."""

    def __init__(self, decoder: PromptDecoder) -> None:
        super().__init__()
        self.decoder = decoder

    def forward(self, image_embeddings, point_coords, point_labels):
        h, w = image_embeddings.shape[2], image_embeddings.shape[3]
        mask_input = torch.zeros(1, 1, 2 * h, 2 * w)
        has_mask = torch.zeros(1)
        logits, iou = self.decoder(image_embeddings, point_coords, point_labels, mask_input, has_mask)
        low_res = F.interpolate(logits, size=(2 * h, 2 * w), mode="bilinear", align_corners=False)
        return iou, low_res


# ----------------------------------------------------------------------------- data


# What the Rust side reads (vision-host/src/image_file.rs): photos are JPEG more often than not.
IMAGE_EXTENSIONS = {".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff"}


class Frames:
    """The data set held in memory at encoder scale: images uint8 [H,W,3], instance ids int32."""

    def __init__(self, roots: list[Path], split: str, encoder_size: int, limit: int, log) -> None:
        """`limit` (0: none) caps the frames taken from each of `roots`."""
        paths: list[tuple[Path, Path]] = []
        for root in roots:
            img_dir = root / "images" / split
            mask_dir = root / "masks" / split
            # Any photo format the Rust side reads; instance masks stay 16-bit PNG.
            found = sorted(p for p in img_dir.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS) if img_dir.is_dir() else []
            if limit > 0:
                found = found[:limit]
            if not found:
                raise SystemExit(f"no images under {img_dir}")
            paths += [(p, mask_dir) for p in found]
        self.images: list[np.ndarray] = []
        self.masks: list[np.ndarray] = []
        self.ids: list[np.ndarray] = []
        t0 = time.time()
        for k, (path, mask_dir) in enumerate(paths):
            img = Image.open(path).convert("RGB")
            inst = Image.open(mask_dir / f"{path.stem}.png")
            scale = encoder_size / max(img.size)
            if abs(scale - 1.0) > 1e-6:
                size = (round(img.size[0] * scale), round(img.size[1] * scale))
                img = img.resize(size, Image.BILINEAR)
                inst = inst.resize(size, Image.NEAREST)
            m = np.array(inst, dtype=np.int32)
            ids = np.unique(m)
            self.images.append(np.array(img, dtype=np.uint8))
            self.masks.append(m)
            self.ids.append(ids[ids > 0])
            if (k + 1) % 500 == 0:
                log(f"loaded {k + 1}/{len(paths)} {split} frames ({time.time() - t0:.0f} s)")
        log(f"loaded {len(paths)} {split} frames in {time.time() - t0:.0f} s")

    def __len__(self) -> int:
        return len(self.images)


def normalise(img: np.ndarray) -> np.ndarray:
    """uint8 HWC -> float CHW with SAM's mean and std."""
    x = img.astype(np.float32)
    x = (x - np.array(PIXEL_MEAN, dtype=np.float32)) / np.array(PIXEL_STD, dtype=np.float32)
    return x.transpose(2, 0, 1)


def sample_prompt(rng: random.Random, ys: np.ndarray, xs: np.ndarray, other: np.ndarray | None):
    """One prompt for an instance: a jittered box (like a detector's), points, or both.

    Returns coords [N,2], labels [N] (padded to 4 with -1).
    """
    x0, x1 = xs.min(), xs.max() + 1
    y0, y1 = ys.min(), ys.max() + 1
    bw, bh = x1 - x0, y1 - y0
    kind = rng.random()
    pts: list[tuple[float, float, float]] = []
    if kind < 0.6:
        j = 0.08
        pts.append((x0 + rng.gauss(0, j * bw), y0 + rng.gauss(0, j * bh), 2.0))
        pts.append((x1 + rng.gauss(0, j * bw), y1 + rng.gauss(0, j * bh), 3.0))
        if rng.random() < 0.3:
            k = rng.randrange(len(xs))
            pts.append((xs[k] + 0.5, ys[k] + 0.5, 1.0))
    else:
        k = rng.randrange(len(xs))
        pts.append((xs[k] + 0.5, ys[k] + 0.5, 1.0))
        if rng.random() < 0.3:
            k = rng.randrange(len(xs))
            pts.append((xs[k] + 0.5, ys[k] + 0.5, 1.0))
        if other is not None and len(other[0]) > 0 and rng.random() < 0.3:
            k = rng.randrange(len(other[0]))
            pts.append((other[1][k] + 0.5, other[0][k] + 0.5, 0.0))
    while len(pts) < 4:
        pts.append((0.0, 0.0, -1.0))
    arr = np.array(pts, dtype=np.float32)
    return arr[:, :2], arr[:, 2]


def jitter_colour(img: np.ndarray, rng: random.Random) -> np.ndarray:
    """The crop with its colours scrambled: channels in a random order, mixed
    part way to grey, and a random contrast and brightness. A red apple may
    come out green or grey, so its colour stops telling where it ends."""
    x = img[:, :, rng.sample(range(3), 3)].astype(np.float32)
    grey = x.mean(axis=2, keepdims=True)
    keep = rng.uniform(0.0, 1.0)
    x = keep * x + (1.0 - keep) * grey
    x = (x - 128.0) * rng.uniform(0.6, 1.4) + 128.0 + rng.uniform(-40.0, 40.0)
    return np.clip(x, 0, 255).astype(np.uint8)


def make_batch(frames: Frames, rng: random.Random, args):
    """Crops [B,3,c,c], per prompt: crop index, coords, labels and the target mask [P,c,c]."""
    c = args.crop
    crops, owners, coords, labels, targets = [], [], [], [], []
    while len(crops) < args.batch:
        k = rng.randrange(len(frames))
        img, inst, ids = frames.images[k], frames.masks[k], frames.ids[k]
        h, w = inst.shape
        if len(ids) == 0:
            continue
        # Centre the crop near a random instance so most crops hold food.
        target_id = ids[rng.randrange(len(ids))]
        ys, xs = np.nonzero(inst == target_id)
        # Scale augmentation: the paper mode encodes box crops resized to the
        # encoder size (up to about 4x), the fast mode whole frames (1x).
        zoom = 1.0 if rng.random() < 0.4 else math.exp(rng.uniform(math.log(0.75), math.log(args.max_zoom)))
        side = max(16, int(round(c / zoom)))
        cy = int(ys.mean()) + rng.randint(-side // 3, side // 3)
        cx = int(xs.mean()) + rng.randint(-side // 3, side // 3)
        y0 = min(max(cy - side // 2, 0), max(h - side, 0))
        x0 = min(max(cx - side // 2, 0), max(w - side, 0))
        src_img = np.zeros((side, side, 3), dtype=np.uint8)
        src_inst = np.zeros((side, side), dtype=np.int32)
        sub = img[y0 : y0 + side, x0 : x0 + side]
        src_img[: sub.shape[0], : sub.shape[1]] = sub
        src_inst[: sub.shape[0], : sub.shape[1]] = inst[y0 : y0 + side, x0 : x0 + side]
        if side == c:
            crop_img, crop_inst = src_img, src_inst
        else:
            crop_img = np.array(Image.fromarray(src_img).resize((c, c), Image.BILINEAR))
            crop_inst = np.array(Image.fromarray(src_inst).resize((c, c), Image.NEAREST), dtype=np.int32)
        present = [i for i in np.unique(crop_inst) if i > 0 and (crop_inst == i).sum() >= 40]
        if not present:
            continue
        # No draw at all without jitter: the default model's recipe keeps its random stream.
        if args.colour_jitter > 0 and rng.random() < args.colour_jitter:
            crop_img = jitter_colour(crop_img, rng)
        b = len(crops)
        crops.append(normalise(crop_img))
        rng.shuffle(present)
        for i in present[: args.prompts]:
            m = crop_inst == i
            ys, xs = np.nonzero(m)
            other = np.nonzero((crop_inst != i) & (crop_inst > 0))
            pc, pl = sample_prompt(rng, ys, xs, other)
            owners.append(b)
            coords.append(pc)
            labels.append(pl)
            targets.append(m.astype(np.float32))
        # Sometimes a point on the board: the model should answer with (almost) nothing.
        if rng.random() < 0.25:
            bys, bxs = np.nonzero(crop_inst == 0)
            if len(bys) > 0:
                k2 = rng.randrange(len(bys))
                pts = np.array([[bxs[k2] + 0.5, bys[k2] + 0.5], [0, 0], [0, 0], [0, 0]], dtype=np.float32)
                owners.append(b)
                coords.append(pts)
                labels.append(np.array([1.0, -1.0, -1.0, -1.0], dtype=np.float32))
                targets.append(np.zeros((c, c), dtype=np.float32))
    return (
        torch.from_numpy(np.stack(crops)),
        torch.tensor(owners, dtype=torch.int64),
        torch.from_numpy(np.stack(coords)),
        torch.from_numpy(np.stack(labels)),
        torch.from_numpy(np.stack(targets)),
    )


def losses(logits_lr: torch.Tensor, iou_pred: torch.Tensor, target: torch.Tensor):
    """BCE + dice at full resolution, IoU-head MSE; returns (total, mask IoU per prompt)."""
    logits = F.interpolate(logits_lr, size=target.shape[-2:], mode="bilinear", align_corners=False)[:, 0]
    bce = F.binary_cross_entropy_with_logits(logits, target)
    prob = torch.sigmoid(logits)
    inter = (prob * target).sum((1, 2))
    dice = 1.0 - (2.0 * inter + 1.0) / (prob.sum((1, 2)) + target.sum((1, 2)) + 1.0)
    with torch.no_grad():
        pred = (logits > 0).float()
        i = (pred * target).sum((1, 2))
        u = ((pred + target) > 0).float().sum((1, 2))
        iou = torch.where(u > 0, i / torch.clamp(u, min=1.0), torch.ones_like(u))
    iou_loss = F.mse_loss(iou_pred[:, 0], iou)
    return bce + dice.mean() + iou_loss, iou, iou_loss


# ----------------------------------------------------------------------------- export


def export(encoder: Encoder, decoder: PromptDecoder, args, out: Path, log) -> dict:
    """Write encoder.onnx, decoder.onnx and decoder-edgesam.onnx; return their facts."""
    out.mkdir(parents=True, exist_ok=True)
    encoder.eval()
    decoder.eval()
    s = args.encoder_size
    h = s // STRIDE
    img = torch.zeros(1, 3, s, s)
    torch.onnx.export(
        encoder,
        (img,),
        str(out / "encoder.onnx"),
        input_names=["input_image"],
        output_names=["image_embeddings"],
        opset_version=args.opset,
        dynamo=False,
    )
    emb = torch.zeros(1, args.embed_dim, h, h)
    coords = torch.tensor([[[10.0, 10.0], [60.0, 80.0]]])
    labels = torch.tensor([[2.0, 3.0]])
    mask_input = torch.zeros(1, 1, 2 * h, 2 * h)
    has_mask = torch.zeros(1)
    orig = torch.tensor([480.0, 640.0])
    torch.onnx.export(
        SamDecoderExport(decoder, s),
        (emb, coords, labels, mask_input, has_mask, orig),
        str(out / "decoder.onnx"),
        input_names=["image_embeddings", "point_coords", "point_labels", "mask_input", "has_mask_input", "orig_im_size"],
        output_names=["masks", "iou_predictions", "low_res_masks"],
        dynamic_axes={"point_coords": {1: "num_points"}, "point_labels": {1: "num_points"}, "masks": {2: "height", 3: "width"}},
        opset_version=args.opset,
        dynamo=False,
    )
    torch.onnx.export(
        EdgeSamDecoderExport(decoder),
        (emb, coords, labels),
        str(out / "decoder-edgesam.onnx"),
        input_names=["image_embeddings", "point_coords", "point_labels"],
        output_names=["scores", "masks"],
        dynamic_axes={"point_coords": {1: "num_points"}, "point_labels": {1: "num_points"}},
        opset_version=args.opset,
        dynamo=False,
    )
    import onnx  # noqa: PLC0415

    facts = {}
    for name in ("encoder.onnx", "decoder.onnx", "decoder-edgesam.onnx"):
        model = onnx.load(str(out / name))
        meta = model.metadata_props.add()
        meta.key = "robochop"
        meta.value = json.dumps({"model": "robochop-promptseg", "encoder_size": s, "embed_dim": args.embed_dim, "seed": args.seed})
        onnx.save(model, str(out / name))
        facts[name] = {
            "inputs": [i.name for i in model.graph.input],
            "outputs": [o.name for o in model.graph.output],
            "bytes": (out / name).stat().st_size,
        }
        log(f"exported {name}: inputs {facts[name]['inputs']} outputs {facts[name]['outputs']}")
    return facts


# ----------------------------------------------------------------------------- main


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    log_file = open(args.out / "train.log", "a", encoding="utf-8")

    def log(msg: str) -> None:
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        print(line, flush=True)
        log_file.write(line + "\n")
        log_file.flush()

    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    rng = random.Random(args.seed)
    torch.set_num_threads(args.threads)
    log(f"args: {vars(args)}")

    train = Frames(args.data, "train", args.encoder_size, args.limit, log)
    val = Frames(args.data, "val", args.encoder_size, min(args.limit, 60) if args.limit else 60, log)
    encoder = Encoder(args.embed_dim)
    decoder = PromptDecoder(args.embed_dim, args.encoder_size)
    n_params = sum(p.numel() for p in encoder.parameters()) + sum(p.numel() for p in decoder.parameters())
    log(f"parameters: {n_params}")
    params = list(encoder.parameters()) + list(decoder.parameters())
    opt = torch.optim.AdamW(params, lr=args.lr, weight_decay=1e-4)
    steps = max(1, int(args.epochs * len(train) / args.batch))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps, pct_start=0.05)
    t0 = time.time()
    stopped_early = False
    run_iou = []
    for step in range(steps):
        encoder.train()
        decoder.train()
        crops, owners, coords, labels, targets = make_batch(train, rng, args)
        emb = encoder(crops)
        logits, iou_pred = decoder(
            emb[owners], coords, labels, torch.zeros(len(owners), 1, 2 * emb.shape[2], 2 * emb.shape[3]), torch.zeros(len(owners))
        )
        loss, iou, iou_loss = losses(logits, iou_pred, targets)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        run_iou.extend(iou.tolist())
        if (step + 1) % 50 == 0 or step == 0:
            elapsed = time.time() - t0
            log(
                f"step {step + 1}/{steps} loss {loss.item():.4f} iou-head mse {iou_loss.item():.4f} "
                f"train mask IoU {np.mean(run_iou[-400:]):.3f} ({elapsed:.0f} s, {elapsed / (step + 1):.2f} s/step)"
            )
        if args.time_minutes > 0 and time.time() - t0 > args.time_minutes * 60:
            log(f"time budget reached after {step + 1} steps")
            stopped_early = True
            break
    train_s = time.time() - t0
    # Validation on held-back frames of the same seed (the accuracy report uses unseen seeds).
    encoder.eval()
    decoder.eval()
    vrng = random.Random(12345)
    vals = []
    with torch.no_grad():
        for _ in range(20):
            crops, owners, coords, labels, targets = make_batch(val, vrng, args)
            emb = encoder(crops)
            logits, iou_pred = decoder(
                emb[owners], coords, labels, torch.zeros(len(owners), 1, 2 * emb.shape[2], 2 * emb.shape[3]), torch.zeros(len(owners))
            )
            _, iou, _ = losses(logits, iou_pred, targets)
            vals.extend(iou.tolist())
    log(f"validation mask IoU (crops, mixed prompts) {np.mean(vals):.3f} over {len(vals)} prompts")
    torch.save({"encoder": encoder.state_dict(), "decoder": decoder.state_dict(), "args": vars(args)}, args.out / "last.pt")
    summary = {
        "train_seconds": round(train_s, 1),
        "steps": step + 1,
        "planned_steps": steps,
        "stopped_early": stopped_early,
        "parameters": n_params,
        "val_mask_iou": round(float(np.mean(vals)), 4),
        "args": {k: str(v) for k, v in vars(args).items()},
    }
    if args.export_dir is not None:
        summary["files"] = export(encoder, decoder, args, args.export_dir, log)
        (args.export_dir / "train_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    log(f"done in {train_s:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
