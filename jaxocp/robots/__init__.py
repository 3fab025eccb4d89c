"""Robot presets: MJCF files shipped in ``mjcf/`` and the paper's problems."""

from __future__ import annotations

import os
from pathlib import Path

from jaxocp.errors import JaxocpInputError

MJCF_DIR = Path(os.environ.get("JAXOCP_MJCF_DIR", Path(__file__).resolve().parents[2] / "mjcf"))


def mjcf_path(name: str) -> Path:
    """Path of a shipped MJCF model by stem (e.g. ``manutec_r3m2``)."""
    path = MJCF_DIR / f"{name}.xml"
    if not path.is_file():
        available = sorted(p.stem for p in MJCF_DIR.glob("*.xml"))
        raise JaxocpInputError(f"no shipped MJCF model {name!r} in {MJCF_DIR}; available: {available}")
    return path
