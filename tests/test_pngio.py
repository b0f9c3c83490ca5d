"""Tests for meshbake.io.png.

Ground truth never comes from the code under test: expected integers are
computed here with numpy, files are decoded by Pillow (an independent
decoder), and 16-bit files for the reader are built by a small spec-following
PNG writer in this file.
"""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image, PngImagePlugin

from meshbake.core.errors import InputError
from meshbake.io.png import encode_png, read_png, to_luminance, write_png

SHAPES = {"gray": (13, 17), "rgb": (11, 9, 3), "rgba": (7, 12, 4)}
PILLOW_MODE = {"gray": "L", "rgb": "RGB", "rgba": "RGBA"}


# ------------------------------------------------------ independent helpers


def chunk_names(data: bytes) -> list[bytes]:
    """Chunk types of a PNG, parsed straight from the bytes."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    names, pos = [], 8
    while pos < len(data):
        (length,) = struct.unpack_from(">I", data, pos)
        names.append(data[pos + 4 : pos + 8])
        pos += 12 + length
    return names


def png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def reference_png(samples: np.ndarray, color_type: int, kinds=(0, 1, 2, 3, 4), interlace=0) -> bytes:
    """A 16-bit PNG filtered byte by byte as the spec says (row y uses kinds[y % n])."""
    h, w = samples.shape[:2]
    raw = samples.astype(">u2").tobytes()
    stride = len(raw) // h
    bpp = stride // w
    out, prior = bytearray(), bytes(stride)
    for y in range(h):
        row, kind = raw[y * stride : (y + 1) * stride], kinds[y % len(kinds)]
        out.append(kind)
        for i in range(stride):
            a = row[i - bpp] if i >= bpp else 0
            c = prior[i - bpp] if i >= bpp else 0
            predicted = (0, a, prior[i], (a + prior[i]) // 2, paeth(a, prior[i], c))[kind]
            out.append((row[i] - predicted) % 256)
        prior = row
    ihdr = struct.pack(">IIBBBBB", w, h, 16, color_type, 0, 0, interlace)
    return (
        b"\x89PNG\r\n\x1a\n"
        + png_chunk(b"IHDR", ihdr)
        + png_chunk(b"IDAT", zlib.compress(bytes(out)))
        + png_chunk(b"IEND", b"")
    )


def quantised(values: np.ndarray, bits: int) -> np.ndarray:
    return np.rint(np.clip(values, 0, 1) * (2**bits - 1)).astype(np.int64)


# ------------------------------------------------------------- round trips


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_float_round_trip_is_exact(tmp_path, bits, kind):
    values = np.random.default_rng(bits).uniform(-0.2, 1.2, SHAPES[kind])  # also exercises clipping
    path = write_png(tmp_path / "map.png", values, bit_depth=bits)
    array, info = read_png(path)
    assert array.dtype == np.float64 and array.shape == values.shape
    assert array.min() >= 0.0 and array.max() <= 1.0
    assert np.array_equal(quantised(array, bits), quantised(values, bits))
    channels = 1 if values.ndim == 2 else values.shape[2]
    assert info == {"bit_depth": bits, "channels": channels, "text": {}, "width": values.shape[1], "height": values.shape[0]}


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_integer_arrays_are_written_as_is(tmp_path, bits, kind):
    dtype = np.uint8 if bits == 8 else np.uint16
    ints = np.random.default_rng(3).integers(0, 2**bits, SHAPES[kind], dtype=dtype)
    array, _ = read_png(write_png(tmp_path / "ints.png", ints, bit_depth=bits))
    assert np.array_equal(np.rint(array * (2**bits - 1)).astype(np.int64), ints)


def test_quantisation_rounds_to_nearest():
    values = np.array([[0.0, 0.5 / 255, 0.51 / 255, 1.49 / 255, 1.0]])
    decoded = np.asarray(Image.open(io.BytesIO(encode_png(values))))
    assert decoded.tolist() == [[0, 0, 1, 1, 255]]  # 0.5 rounds half to even, like round()


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_pillow_decodes_8bit_output(kind):
    ints = np.random.default_rng(4).integers(0, 256, SHAPES[kind], dtype=np.uint8)
    im = Image.open(io.BytesIO(encode_png(ints)))
    assert im.mode == PILLOW_MODE[kind]
    assert np.array_equal(np.asarray(im), ints)


def test_pillow_decodes_16bit_gray_output_exactly():
    ints = np.random.default_rng(5).integers(0, 65536, (19, 23), dtype=np.uint16)
    ints[0, :3] = (0x0102, 0xFF00, 0x00FF)  # byte order shows in these
    im = Image.open(io.BytesIO(encode_png(ints, bit_depth=16)))
    assert im.mode == "I;16"
    assert np.array_equal(np.asarray(im).astype(np.int64), ints)


def test_16bit_samples_are_big_endian():
    data = encode_png(np.array([[0x0102, 0xA0B0]], np.uint16), bit_depth=16)
    pos = data.index(b"IDAT")
    (length,) = struct.unpack(">I", data[pos - 4 : pos])
    assert zlib.decompress(data[pos + 4 : pos + 4 + length])[1:] == b"\x01\x02\xa0\xb0"


def test_row_zero_is_the_top_row():
    image = np.zeros((6, 5, 3))
    image[0] = 1.0
    im = Image.open(io.BytesIO(encode_png(image)))
    assert im.getpixel((0, 0)) == (255, 255, 255)
    assert im.getpixel((0, 5)) == (0, 0, 0)


def test_large_image_spanning_several_bands(tmp_path):
    # Taller than one encoding band, so rows are filtered across band edges.
    ints = np.random.default_rng(6).integers(0, 256, (700, 160, 3), dtype=np.uint8)
    ints[::2] = ints[1::2]  # some redundancy for zlib
    data = encode_png(ints)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(data))), ints)


# ----------------------------------------------------------- chunks, text


def test_text_chunks_round_trip(tmp_path):
    text = {"meshbake:height_min": "-0.0125", "meshbake:space": "tangent", "note": "Snowman ☃ (iTXt)"}
    data = encode_png(np.zeros((2, 2)), text=text)
    assert set(Image.open(io.BytesIO(data)).text.items()) == set(text.items())  # Pillow agrees
    path = tmp_path / "t.png"
    path.write_bytes(data)
    assert read_png(path)[1]["text"] == text
    path16 = write_png(tmp_path / "t16.png", np.zeros((2, 2, 3)), bit_depth=16, text=text)
    assert read_png(path16)[1]["text"] == text


def test_reads_compressed_text_written_by_pillow(tmp_path):
    meta = PngImagePlugin.PngInfo()
    meta.add_text("plain", "a")
    meta.add_text("zipped", "b" * 200, zip=True)
    meta.add_itxt("intl", "ünï", zip=True)
    Image.new("L", (3, 2)).save(tmp_path / "z.png", pnginfo=meta)
    assert read_png(tmp_path / "z.png")[1]["text"] == {"plain": "a", "zipped": "b" * 200, "intl": "ünï"}


@pytest.mark.parametrize("bits", [8, 16])
def test_no_colour_management_chunks(bits):
    names = chunk_names(encode_png(np.zeros((4, 4, 4)), bit_depth=bits, text={"k": "v"}))
    assert names[0] == b"IHDR" and names[-1] == b"IEND" and b"IDAT" in names
    assert not {b"gAMA", b"sRGB", b"iCCP", b"cHRM"} & set(names)
    assert set(names) <= {b"IHDR", b"tEXt", b"IDAT", b"IEND"}


@pytest.mark.parametrize("key", ["", "x" * 80, " lead", "two  spaces", "snow☃"])
def test_invalid_text_keywords_are_refused(key):
    with pytest.raises(ValueError):
        encode_png(np.zeros((1, 1)), text={key: "v"})


# ------------------------------------------------- reading other encoders


CASES_16 = {  # name: (colour type, channels, shape read back)
    "gray": (0, 1, (5, 6)),
    "gray+alpha": (4, 2, (5, 6)),
    "rgb": (2, 3, (5, 6, 3)),
    "rgba": (6, 4, (5, 6, 4)),
}


@pytest.mark.parametrize("kinds", [(0, 1, 2, 3, 4), (4,), (3,), (1, 2, 0)], ids=["mixed", "paeth", "average", "no-left-dependence"])
@pytest.mark.parametrize("case", sorted(CASES_16))
def test_reads_16bit_pngs_with_every_filter_type(tmp_path, case, kinds):
    color_type, channels, shape = CASES_16[case]
    rng = np.random.default_rng(7)
    ints = rng.integers(0, 65536, (5, 6, channels))
    ints[2:] = rng.integers(0, 5, (3, 6, channels)) * 257  # bytes 0-4: Paeth ties, tie-breaking matters
    path = tmp_path / "ref.png"
    path.write_bytes(reference_png(ints, color_type, kinds))
    array, info = read_png(path)
    assert array.shape == shape and info["bit_depth"] == 16 and info["channels"] == channels
    expected = ints[..., 0] if channels <= 2 else ints  # gray+alpha drops alpha
    assert np.array_equal(np.rint(array * 65535).astype(np.int64), expected)


def test_reads_16bit_gray_written_by_pillow(tmp_path):
    y, x = np.mgrid[:40, :50]
    ints = (x * 900 + y * 300 + np.random.default_rng(8).integers(0, 7, x.shape)).astype(np.uint16)
    Image.fromarray(ints).save(tmp_path / "g.png")
    array, info = read_png(tmp_path / "g.png")
    assert info["bit_depth"] == 16
    assert np.array_equal(np.rint(array * 65535).astype(np.uint16), ints)


def test_refuses_interlaced_16bit_colour(tmp_path):
    path = tmp_path / "interlaced.png"
    path.write_bytes(reference_png(np.zeros((2, 2, 3), np.uint16), 2, interlace=1))
    with pytest.raises(InputError, match="interlaced.png: .*interlaced"):
        read_png(path)


@pytest.mark.parametrize("fmt", ["TGA", "BMP", "JPEG"])
def test_reads_other_formats_through_pillow(tmp_path, fmt):
    ints = np.random.default_rng(9).integers(0, 256, (8, 10, 3), dtype=np.uint8)
    path = tmp_path / f"tex.{fmt.lower()}"
    Image.fromarray(ints).save(path, format=fmt)
    array, info = read_png(path)
    assert array.shape == (8, 10, 3) and info["bit_depth"] == 8 and info["channels"] == 3
    if fmt != "JPEG":  # lossless formats come back exactly
        assert np.array_equal(np.rint(array * 255).astype(np.uint8), ints)


def test_palette_png_with_transparency_reads_as_rgba(tmp_path):
    im = Image.new("P", (4, 3))
    im.putpalette([255, 0, 0, 0, 0, 255] + [0] * 762)
    im.putpixel((1, 0), 1)
    im.save(tmp_path / "p.png", transparency=0)
    array, info = read_png(tmp_path / "p.png")
    assert array.shape == (3, 4, 4) and info["channels"] == 4
    assert array[0, 0].tolist() == [1, 0, 0, 0] and array[0, 1].tolist() == [0, 0, 1, 1]


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize("content", [b"", b"this is not an image at all", b"\x89PNG\r\n\x1a\n\x00\x00"])
def test_undecodable_files_raise_input_error_naming_the_file(tmp_path, content):
    path = tmp_path / "height.png"
    path.write_bytes(content)
    with pytest.raises(InputError, match=r"height\.png: not a decodable image \(") as err:
        read_png(path)
    assert "\n" not in str(err.value)


def test_corrupt_and_truncated_pngs_raise_input_error(tmp_path):
    data = bytearray(encode_png(np.random.default_rng(10).random((16, 16, 3))))
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    data[data.index(b"IDAT") + 20] ^= 0xFF
    (tmp_path / "flipped.png").write_bytes(data)
    for name in ("cut.png", "flipped.png"):
        with pytest.raises(InputError, match=rf"{name}: not a decodable image"):
            read_png(tmp_path / name)


def test_missing_file_raises_input_error(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.png: no such file"):
        read_png(tmp_path / "nothing.png")


@pytest.mark.parametrize(
    "array, bits",
    [
        (np.full((2, 2), np.nan), 8),
        (np.zeros((2, 2), np.int64), 8),
        (np.zeros((2, 2), np.uint8), 16),
        (np.zeros((2, 2, 2)), 8),
        (np.zeros((0, 3)), 8),
        (np.zeros((2, 2)), 12),
    ],
)
def test_bad_arrays_are_refused(array, bits):
    with pytest.raises(ValueError):
        encode_png(array, bit_depth=bits)


# ------------------------------------------------------------------- misc


def test_write_png_leaves_no_temporary_file(tmp_path):
    result = write_png(tmp_path / "out" / "normal.png", np.ones((3, 3, 3)))
    assert result == tmp_path / "out" / "normal.png"
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["normal.png"]


def test_to_luminance_uses_rec709_weights():
    rgba = np.array([[[1, 0, 0, 0.3], [0, 1, 0, 1], [0, 0, 1, 1], [1, 1, 1, 0]]], dtype=float)
    assert np.allclose(to_luminance(rgba), [[0.2126, 0.7152, 0.0722, 1.0]])
    assert np.allclose(to_luminance(rgba[..., :3]), [[0.2126, 0.7152, 0.0722, 1.0]])
    gray = np.random.default_rng(11).random((3, 4))
    assert np.array_equal(to_luminance(gray), gray) and to_luminance(gray).shape == (3, 4)


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_texture_decoding_reads_the_stored_codes_through_the_curve(bits, channels):
    """A texture is decoded from its stored codes (one table lookup each): it must equal the codes put
    through sRGB's closed-form curve (colour) or taken as they are (data), alpha linear and kept for gray +
    alpha too (the reader drops it only for height maps); and its samplers read the same values."""
    from helpers import plain_png
    from test_texture_sampler import reference

    from meshbake.io.png_read import read_png_bytes
    from meshbake.io.surface import Texture

    rng = np.random.default_rng(bits * 10 + channels)
    top = (1 << bits) - 1
    codes = rng.integers(0, top + 1, (5, 7, channels) if channels > 1 else (5, 7))
    data = plain_png(codes, bits)
    raw, _ = read_png_bytes(data, levels=True)
    floats, _ = read_png_bytes(data)
    gray = codes if channels == 1 else codes[..., 0] if channels == 2 else codes
    assert raw.dtype.kind in "ui" and np.array_equal(raw / top, floats) and np.array_equal(raw, gray)
    rgb = np.repeat(codes.reshape(5, 7, -1)[..., :1], 3, axis=2) if channels <= 2 else codes[..., :3]
    c = rgb / top
    curve = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    alpha = codes[..., -1] / top if channels in (2, 4) else np.ones((5, 7))
    uv = rng.uniform(-1.2, 2.3, (2, 60))
    for srgb, want in ((True, curve), (False, c)):
        tex = Texture("t", lambda: data)
        got = tex.decoded("m", srgb)
        assert got.dtype == np.float32 and got.shape == (5, 7, 4)
        assert np.abs(got[..., :3] - want).max() < 1e-7
        assert np.abs(got[..., 3] - alpha).max() < 1e-7
        truth = np.concatenate([want, alpha[..., None]], axis=2)
        for wrap, which in ((("repeat", "mirror"), None), (("clamp", "repeat"), (2, 3)), (("mirror", "clamp"), (1,))):
            sampled = tex.sampler("m", srgb, wrap, which).sample(uv)
            expect = np.array([reference(truth, u, v, wrap) for u, v in uv.T]).T[list(which or range(4))]
            assert sampled.shape == expect.shape and np.abs(sampled - expect).max() < 1e-6


def test_a_float_texture_is_decoded_once_for_all_its_samplers(monkeypatch):
    """A float image (a 32-bit TIFF: Pillow's mode F) is decoded once: ``decoded`` and every sampler (two
    wraps, a channel subset) read that one decode, and they read its values (gray: R = G = B, alpha 1)."""
    import io

    from PIL import Image
    from test_texture_sampler import reference

    import meshbake.io.texture as texture

    values = np.random.default_rng(5).random((6, 5)).astype(np.float32)
    buf = io.BytesIO()
    Image.fromarray(values, mode="F").save(buf, format="TIFF")
    calls = []
    real = texture._decode
    monkeypatch.setattr(texture, "_decode", lambda *a: calls.append(1) or real(*a))
    tex = texture.Texture("height.tif", lambda: buf.getvalue())
    uv = np.random.default_rng(6).uniform(-0.5, 1.5, (2, 40))
    truth = np.concatenate([np.repeat(values[..., None], 3, axis=2), np.ones((6, 5, 1))], axis=2)
    for wrap, which in ((("repeat", "repeat"), None), (("clamp", "mirror"), (0, 3))):
        got = tex.sampler("m", False, wrap, which).sample(uv)
        expect = np.array([reference(truth, u, v, wrap) for u, v in uv.T]).T[list(which or range(4))]
        assert np.abs(got - expect).max() < 1e-6
    assert np.array_equal(tex.decoded("m", False), truth.astype(np.float32)) and len(calls) == 1


def test_a_texture_is_read_once_however_many_ask_at_once():
    """Read (and a sampler made) ahead on threads while the maps ask for it: one read, and an unreadable
    texture's error is raised to the one that asks, naming the material and the texture."""
    import threading

    from helpers import plain_png

    from meshbake.core.threads import Ahead
    from meshbake.io.texture import Texture

    reads = []
    gate = threading.Event()

    def read():
        reads.append(1)
        gate.wait(5)
        return plain_png(np.arange(12).reshape(3, 4), 8)

    tex = Texture("slow.png", read)
    ahead = Ahead([lambda: tex.sampler("m", True, ("repeat", "repeat")), lambda: tex.codes("m2")], threads=1)
    askers = [threading.Thread(target=tex.codes, args=("m",)) for _ in range(3)]
    [a.start() for a in askers]
    gate.set()
    ahead.help()  # the task no thread has started: run here
    [a.join(5) for a in askers]
    assert len(reads) == 1 and np.array_equal(tex.codes("m")[0][..., 0], np.arange(12).reshape(3, 4))
    bad = Texture("broken.png", lambda: b"not an image")
    Ahead([lambda: bad.codes("painted")], threads=1)
    with pytest.raises(InputError, match=r"^material 'painted': texture broken.png: not a decodable image"):
        bad.codes("painted")


def test_8bit_srgb_codes_match_the_curve_rounded():
    """srgb_8bit (a table of code thresholds) against the closed-form curve, rounded to 8 bits: the same
    code for every value away from a threshold, and the right side of each threshold."""
    from meshbake.io.texture import srgb_8bit, srgb_codes, srgb_to_linear

    rng = np.random.default_rng(5)
    c = np.concatenate([rng.uniform(-0.2, 1.2, 200_000), np.linspace(0.0, 1.0, 100_001)])
    for values in (c, c.astype(np.float32)):  # float32: the maps' own type
        x = np.clip(values.astype(np.float64), 0, 1)
        curve = np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055)
        assert np.array_equal(np.rint(srgb_8bit(values).astype(np.float64) * 255), np.rint(curve * 255))
    half = srgb_to_linear((np.arange(255) + 0.5) / 255)  # where code k turns into k + 1
    below, above = half * (1 - 1e-9), half * (1 + 1e-9)
    assert np.array_equal(np.rint(srgb_8bit(below) * 255.0), np.arange(255))
    assert np.array_equal(np.rint(srgb_8bit(above) * 255.0), np.arange(1, 256))
    # float32 values right at a threshold: the last one below it and the first at or above it
    first = half.astype(np.float32)
    first = np.where(first.astype(np.float64) < half, np.nextafter(first, np.float32(2)), first)
    last = np.nextafter(first, np.float32(-1))
    assert (last.astype(np.float64) < half).all() and (first.astype(np.float64) >= half).all()
    assert np.array_equal(srgb_codes(last), np.arange(255)) and np.array_equal(srgb_codes(first), np.arange(1, 256))
