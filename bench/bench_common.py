"""What the benchmarks share: the JSON header (the device the run used and the JAX version) and how a command line
names solver options."""

from __future__ import annotations

import jax


def device_header(**fields) -> dict:
    """{"device", "device_kind", "jax"} of this process's first device, then ``fields``."""
    device = jax.devices()[0]
    return {"device": str(device), "device_kind": device.device_kind, "jax": jax.__version__, **fields}


def parse_variant(text: str) -> dict:
    """``"a=1,b=2"`` -> {"a": 1, "b": 2} (ints, floats or names)."""
    out = {}
    for item in filter(None, text.split(",")):
        key, value = item.split("=")
        for kind in (int, float, str):
            try:
                out[key] = kind(value)
                break
            except ValueError:
                continue
    return out


def solver_of(spec: str):
    """A solver for ``jaxocp.solve`` from ``"ipopt"``, ``"ipm"`` or one with options, ``"ipm:mu_strategy=adaptive"``
    (``IPMOptions`` / ``IpoptOptions`` fields as in :func:`parse_variant`)."""
    import jaxocp

    name, _, fields = spec.partition(":")
    if not fields:
        return name
    make, options = {"ipm": (jaxocp.IPM, jaxocp.IPMOptions), "ipopt": (jaxocp.IPOPT, jaxocp.IpoptOptions)}[name]
    return make(options(**parse_variant(fields)))
