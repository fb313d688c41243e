"""The machine a run's figures were computed on: its CPU, numpy's SIMD path and the libraries' versions."""

from __future__ import annotations

import os
from typing import Any

__all__ = ["machine_info"]


def machine_info() -> dict[str, Any]:
    """What a run's figures depend on besides its settings: the machine, the SIMD path numpy's ufuncs
    take on it and the versions of the libraries that compute them. The search ranks on float32
    arithmetic whose last bits follow the SIMD path, so the same seed gives the same front only
    where these are the same."""
    import importlib
    import platform
    from importlib import metadata

    umath: Any = None
    for name in ("numpy._core._multiarray_umath", "numpy.core._multiarray_umath"):  # numpy 2, numpy 1
        try:
            umath = importlib.import_module(name)
            break
        except ImportError:
            pass
    features = getattr(umath, "__cpu_features__", {})
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    versions = {}
    for package in ("numpy", "pymoo", "moocore", "cma", "torch", "gymnasium"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            pass
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "numpy_simd": [k for k in getattr(umath, "__cpu_dispatch__", []) if features.get(k)],
        "versions": versions,
    }
