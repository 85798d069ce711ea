"""Export a Segment Anything model (SAM ViT-B/L/H, MobileSAM) to the two ONNX files vision-host reads.

    python tools/training/export_sam.py --model-type vit_b --checkpoint sam_vit_b_01ec64.pth --out models/sam-vit-b

writes `encoder.onnx` (input `input_image` [1, 3, 1024, 1024], SAM-normalised and padded as
vision-host prepares it; output `image_embeddings` [1, 256, 64, 64]) and `decoder.onnx`
(segment-anything's ONNX decoder, `SamOnnxModel`, all four masks, its final crop made to
follow the image size), then point
`[models] encoder` and `decoder` of a vision-host configuration at them (the script prints the
lines). Weights come from the lab: nothing is downloaded. Without `--checkpoint` the weights are
random, which checks the interface and the speed only, never the masks.

Needs `pip install torch torchvision segment-anything onnx onnxscript` (not in requirements.txt:
a lab with real weights usually has a GPU machine with these already); MobileSAM (`--model-type
vit_t`, TinyViT encoder) also needs its `mobile_sam` package, installed from the MobileSAM
repository (github.com/ChaoningZhang/MobileSAM; it is not on PyPI), and `timm`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model-type", choices=["vit_b", "vit_l", "vit_h", "vit_t"], default="vit_b",
                   help="SAM's ViT-B/L/H, or vit_t for MobileSAM")
    p.add_argument("--checkpoint", type=Path, help="the model's .pth (random weights without it)")
    p.add_argument("--out", type=Path, required=True, help="folder for encoder.onnx and decoder.onnx")
    p.add_argument("--opset", type=int, default=17)
    return p.parse_args(argv)


def _any_size_decoder_class(base):
    """`SamOnnxModel` (segment-anything's, or MobileSAM's copy: `base`), its final crop made traceable.

    Its `mask_postprocessing` crops the padding with `int(...)` of a tensor, which the tracer
    records as the export's constant: masks for an image of another size than the example's come
    out stretched. `index_select` over an `arange` keeps the crop symbolic, so one decoder serves
    the whole frame and every crop of paper mode.
    """
    import torch  # noqa: PLC0415
    from torch.nn import functional as F  # noqa: PLC0415, N812

    class AnySizeDecoder(base):
        def mask_postprocessing(self, masks, orig_im_size):
            masks = F.interpolate(masks, size=(self.img_size, self.img_size), mode="bilinear", align_corners=False)
            pre = self.resize_longest_image_size(orig_im_size, self.img_size).to(torch.int64)
            masks = torch.index_select(masks, 2, torch.arange(pre[0]))
            masks = torch.index_select(masks, 3, torch.arange(pre[1]))
            size = orig_im_size.to(torch.int64)
            return F.interpolate(masks, size=(size[0], size[1]), mode="bilinear", align_corners=False)

    return AnySizeDecoder


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    import torch  # noqa: PLC0415

    if args.model_type == "vit_t":
        from mobile_sam import sam_model_registry  # noqa: PLC0415
        from mobile_sam.utils.onnx import SamOnnxModel  # noqa: PLC0415
    else:
        from segment_anything import sam_model_registry  # noqa: PLC0415
        from segment_anything.utils.onnx import SamOnnxModel  # noqa: PLC0415

    if args.checkpoint is not None and not args.checkpoint.is_file():
        print(f"--checkpoint {args.checkpoint}: no such file", file=sys.stderr)
        return 2
    if args.checkpoint is None:
        print("export_sam: no --checkpoint, so random weights: for interface and speed checks only", file=sys.stderr)
    torch.manual_seed(0)
    sam = sam_model_registry[args.model_type](checkpoint=str(args.checkpoint) if args.checkpoint else None)
    sam.eval()
    args.out.mkdir(parents=True, exist_ok=True)
    size = sam.image_encoder.img_size

    t0 = time.time()
    encoder = args.out / "encoder.onnx"
    with torch.no_grad():
        torch.onnx.export(
            sam.image_encoder,
            (torch.randn(1, 3, size, size),),
            str(encoder),
            input_names=["input_image"],
            output_names=["image_embeddings"],
            opset_version=args.opset,
            dynamo=False,
        )
    print(f"export_sam: {encoder} in {time.time() - t0:.0f} s", file=sys.stderr)

    t0 = time.time()
    decoder = args.out / "decoder.onnx"
    model = _any_size_decoder_class(SamOnnxModel)(sam, return_single_mask=False)
    embed_dim = sam.prompt_encoder.embed_dim
    embed_size = sam.prompt_encoder.image_embedding_size
    mask_size = [4 * x for x in embed_size]
    dummy = {
        "image_embeddings": torch.randn(1, embed_dim, *embed_size),
        "point_coords": torch.randint(0, size, (1, 5, 2), dtype=torch.float),
        "point_labels": torch.randint(0, 4, (1, 5), dtype=torch.float),
        "mask_input": torch.randn(1, 1, *mask_size),
        "has_mask_input": torch.tensor([1], dtype=torch.float),
        "orig_im_size": torch.tensor([480, 640], dtype=torch.float),
    }
    with torch.no_grad():
        torch.onnx.export(
            model,
            tuple(dummy.values()),
            str(decoder),
            input_names=list(dummy.keys()),
            output_names=["masks", "iou_predictions", "low_res_masks"],
            dynamic_axes={"point_coords": {1: "num_points"}, "point_labels": {1: "num_points"}},
            opset_version=args.opset,
            dynamo=False,
        )
    print(f"export_sam: {decoder} in {time.time() - t0:.0f} s", file=sys.stderr)
    print("[models]")
    print(f'encoder = "{encoder}"')
    print(f'decoder = "{decoder}"')
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
