"""Run the Khronos glTF Validator (npm package ``gltf-validator``) from tests.

The package is installed once with ``npm install --prefix <dir> gltf-validator`` where
<dir> is $MESHBAKE_GLTF_VALIDATOR_DIR or ~/.cache/meshbake-gltf-validator, so tests do not
depend on anything outside the repository except node and npm themselves.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
from pathlib import Path


class ValidatorUnavailable(RuntimeError):
    """node or npm is not installed (tests skip on this, and only on this)."""


_SCRIPT = r"""
const v = require("gltf-validator"), fs = require("fs"), path = require("path");
const file = process.argv[1];
v.validateBytes(new Uint8Array(fs.readFileSync(file)), {
  uri: path.basename(file),
  externalResourceFunction: (u) => Promise.resolve(
    new Uint8Array(fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(u))))),
}).then((r) => { process.stdout.write(JSON.stringify(r)); })
  .catch((e) => { console.error(String(e)); process.exit(3); });
"""


def validator_dir() -> Path:
    return Path(os.environ.get("MESHBAKE_GLTF_VALIDATOR_DIR") or Path.home() / ".cache" / "meshbake-gltf-validator")


def ensure_installed() -> Path:
    """Return the node_modules folder holding gltf-validator, installing it if needed."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        raise ValidatorUnavailable(f"glTF validator needs node and npm (node={node}, npm={npm})")
    modules = validator_dir() / "node_modules"
    if (modules / "gltf-validator" / "package.json").is_file():
        return modules
    validator_dir().mkdir(parents=True, exist_ok=True)
    with open(validator_dir() / ".install-lock", "w") as lock:   # test workers (xdist) install it once
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (modules / "gltf-validator" / "package.json").is_file():
            _install(npm)
    return modules


def _install(npm: str) -> None:
    r = subprocess.run([npm, "install", "--prefix", str(validator_dir()), "--no-audit", "--no-fund",
                        "gltf-validator"], capture_output=True, text=True, timeout=600)
    if r.returncode != 0:   # node/npm exist, so a failed install is a real failure, not a skip
        raise RuntimeError(f"npm install gltf-validator failed:\n{r.stdout}\n{r.stderr}")


def validate(path: str | os.PathLike) -> dict:
    """Validate a .glb/.gltf; returns the report's ``issues`` (numErrors, numWarnings, messages, ...)
    with the whole report under the key "report"."""
    modules = ensure_installed()
    env = dict(os.environ, NODE_PATH=str(modules))
    r = subprocess.run([shutil.which("node"), "-e", _SCRIPT, str(path)], capture_output=True, text=True,
                       env=env, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"gltf-validator could not validate {path}: {r.stderr.strip()}")
    report = json.loads(r.stdout)
    return dict(report["issues"], report=report)


def format_messages(issues: dict) -> str:
    names = ["error", "warning", "info", "hint"]
    return "\n".join(f"{names[m['severity']]} {m['code']} {m.get('pointer', '')}: {m['message']}"
                     for m in issues["messages"])
