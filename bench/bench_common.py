"""What the benchmark JSON files start with: the device the run used and the JAX version."""

from __future__ import annotations

import jax


def device_header(**fields) -> dict:
    """{"device", "device_kind", "jax"} of this process's first device, then ``fields``."""
    device = jax.devices()[0]
    return {"device": str(device), "device_kind": device.device_kind, "jax": jax.__version__, **fields}
