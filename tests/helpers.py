"""Helpers the test files share (run the CLI, judge its one-line errors); fixtures live in conftest.py.

``run_cli(*args)`` calls ``meshbake_cli.main.main(argv)`` in this process, catching ``SystemExit``
(``--help``, ``--version``) and capturing stdout and stderr, and answers like ``subprocess.run``
(``returncode``, ``stdout``, ``stderr``). ``run_cli_process(*args)`` spawns ``python -m meshbake_cli.main``:
use it only where the process boundary is what a test judges (signals, exit codes of a dying process,
stdin, a crash hook read from the environment at start-up).
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import pytest

REPO = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def kept_signal_handlers():
    """Put SIGINT and SIGTERM back as they were: main() and meshbake_cli's import install their own."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def run_cli(*args, env=None):
    """The CLI in this process; ``env`` (variables read when the process starts) needs a real process."""
    if env:
        return run_cli_process(*args, env=env)
    with kept_signal_handlers():
        from meshbake_cli.main import main

        out, err = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        try:
            os.chdir(REPO)
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main([str(a) for a in args])
                except SystemExit as exc:  # --help, --version
                    code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        finally:
            os.chdir(cwd)
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue(), args=args)


def run_cli_process(*args, env=None, **kw):
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "meshbake_cli.main", *map(str, args)], capture_output=True,
                          text=True, env=full_env, cwd=REPO, timeout=300, **kw)


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    """A GLB container of ``doc`` and ``binary``, each chunk padded to 4 bytes (written here, not by meshbake)."""
    import json
    import struct

    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    return (struct.pack("<4sII", b"glTF", 2, 28 + len(js) + len(binary)) + struct.pack("<II", len(js), 0x4E4F534A)
            + js + struct.pack("<II", len(binary), 0x004E4942) + binary)


def assert_one_line_error(proc, code, *needles):
    assert proc.returncode == code, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("meshbake: error:")
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def assert_valid_gltf(path):
    """The Khronos validator (npm gltf-validator) finds no error in a baked GLB."""
    from gltf_validator import ValidatorUnavailable, format_messages, validate

    try:
        issues = validate(path)
    except ValidatorUnavailable as exc:
        pytest.skip(str(exc))
    assert issues["numErrors"] == 0, format_messages(issues)


# --- headless Chromium (three.js pages): skipped only where no chromium is installed ---------------
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no chromium installed (apt-get install chromium)")
OFFLINE = ["--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-default-apps"]


def chromium(url: str, *args, budget=2500, until=None):
    """Chromium's run of ``url`` and the page's JavaScript errors. ``until``: a text the dumped DOM holds
    once the page is done; missing it without an error, the page is run again with four times the
    virtual time (a loaded machine can decode the page's images and compile its shaders past the budget)."""
    for attempt in (budget, 4 * budget) if until else (budget,):
        with tempfile.TemporaryDirectory() as profile:   # a profile of its own: test workers run side by side
            cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
                   "--enable-unsafe-swiftshader", "--hide-scrollbars", "--enable-logging=stderr", "--v=0",
                   f"--user-data-dir={profile}", f"--virtual-time-budget={attempt}", *OFFLINE, *args, url]
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        errors = [l for l in proc.stderr.splitlines() if "CONSOLE" in l and ("JSERROR" in l or "Uncaught" in l)]
        if errors or not until or until in proc.stdout:
            break
    return proc, errors


def shot(tmp_path, url: str, size=(512, 256)):
    import numpy as np
    from PIL import Image

    png = tmp_path / f"shot{len(list(tmp_path.glob('shot*')))}.png"
    for budget in (2500, 10000):  # a shot of one colour: the page had not drawn yet (a loaded machine)
        proc, errors = chromium(url, f"--screenshot={png}", f"--window-size={size[0]},{size[1]}", budget=budget)
        assert png.is_file(), proc.stderr[-2000:]
        assert not errors, errors
        image = np.asarray(Image.open(png).convert("RGB"))
        if np.ptp(image) > 0:
            break
    return image


def plain_png(codes, bits: int) -> bytes:
    """A PNG of integer ``codes`` ((H, W) gray or (H, W, C): gray + alpha, RGB, RGBA) at ``bits`` 8 or 16,
    written here (filter 0, one zlib stream) and not by meshbake's writer, which has no gray + alpha."""
    import struct
    import zlib

    import numpy as np

    codes = np.asarray(codes)
    codes = codes[..., None] if codes.ndim == 2 else codes
    h, w, c = codes.shape
    samples = codes.astype(">u2" if bits == 16 else np.uint8).reshape(h, w * c).view(np.uint8)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), samples], axis=1).tobytes()

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))

    ihdr = struct.pack(">IIBBBBB", w, h, bits, {1: 0, 2: 4, 3: 2, 4: 6}[c], 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
