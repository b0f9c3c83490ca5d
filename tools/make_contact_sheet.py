"""Make docs/contact_sheet.png: the bundled sample's main maps, baked by meshbake, tiled with labels.

    python tools/make_contact_sheet.py [--size 512] [--tile 256] [--out docs/contact_sheet.png]

Bakes data/spot_high.ply onto data/spot_low.obj at --size with meshbake.bake, saves the maps as the
CLI does, reads the written PNGs back (16-bit ones at full precision) and tiles them, each scaled to
--tile pixels and labelled with its --maps name, into one RGB PNG with --bits significant bits per
channel (5 by default: the picture stays under 300 KB; the maps themselves are not changed).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

ROOT = Path(__file__).resolve().parent.parent
MAPS = ("normal", "object_normal", "height", "ao", "bent_normal", "thickness", "curvature", "position")
COLUMNS = 4
LABEL = 28  # pixels of label strip under each tile


def bake_maps(size: int, folder: Path) -> dict[str, Path]:
    import meshbake

    result = meshbake.bake(ROOT / "data/spot_high.ply", ROOT / "data/spot_low.obj", size=size, maps=MAPS)
    files = result.save(folder, stem="spot")
    return {name: files[name] for name in MAPS}


def tile_image(path: Path, tile: int) -> Image.Image:
    from meshbake.io.png import read_png

    pixels, _ = read_png(path)  # float in [0, 1], (H, W) or (H, W, C)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    rgb = np.repeat(pixels[..., :1], 3, axis=2) if pixels.shape[2] < 3 else pixels[..., :3]
    image = Image.fromarray(np.round(rgb * 255).astype(np.uint8), "RGB")
    return image.resize((tile, tile), Image.Resampling.LANCZOS)


def contact_sheet(files: dict[str, Path], tile: int) -> Image.Image:
    rows = -(-len(files) // COLUMNS)
    sheet = Image.new("RGB", (COLUMNS * tile, rows * (tile + LABEL)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=18)
    for i, (name, path) in enumerate(files.items()):
        x, y = (i % COLUMNS) * tile, (i // COLUMNS) * (tile + LABEL)
        sheet.paste(tile_image(path, tile), (x, y))
        draw.text((x + tile // 2, y + tile + LABEL // 2), name.replace("_", "-"), fill=(0, 0, 0), font=font,
                  anchor="mm")
    return sheet


def posterise(image: Image.Image, bits: int) -> Image.Image:
    """Keep the top ``bits`` of each channel (centred in the dropped range), so the PNG compresses."""
    drop = 8 - bits
    lut = [min(255, (v >> drop << drop) + (1 << drop >> 1)) for v in range(256)]
    return image.point(lut * 3)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=512, help="bake size (default 512)")
    p.add_argument("--tile", type=int, default=256, help="pixels per tile on the sheet (default 256)")
    p.add_argument("--bits", type=int, default=5, choices=range(1, 9), help="bits per channel kept (default 5)")
    p.add_argument("--out", type=Path, default=ROOT / "docs/contact_sheet.png")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        sheet = contact_sheet(bake_maps(args.size, Path(tmp)), args.tile)
    sheet = posterise(sheet, args.bits)
    sheet.save(args.out, optimize=True)
    print(f"wrote {args.out}: {sheet.width}x{sheet.height}, {args.out.stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
