"""Where and how the benchmark times things: the machine it ran on, and side-by-side sampling.

``time_interleaved`` takes turns between the calls under comparison (one
sample of each per round), so that a burst of load on a shared machine hits
all of them alike; ``rates`` turns its samples into the report's figures;
``machine_info`` is the header of every report (CPU, flags, software, load).
"""

from __future__ import annotations

import gc
import math
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..machine import native


def _cpuinfo() -> dict[str, Any]:
    info: dict[str, Any] = {"model": platform.processor() or platform.machine(), "flags": []}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return info
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key, value = key.strip(), value.strip()
        if key == "model name":
            info["model"] = value
        elif key == "cpu family":
            info["family"] = int(value)
        elif key == "model":
            info["model_number"] = int(value)
        elif key == "cpu MHz":
            info["mhz"] = float(value)
        elif key == "flags":
            info["flags"] = value.split()
            break  # the first processor is enough
    return info


def _git_commit() -> dict[str, Any]:
    here = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit or None, "dirty": bool(dirty) if commit else None}


def machine_info() -> dict[str, Any]:
    """CPU model and flags, OS, and the versions that the figures depend on."""
    import cffi

    from .. import __version__

    from . import peer_deap

    cpu = _cpuinfo()
    flags = cpu.get("flags", [])
    interesting = [f for f in flags if f in ("sse4_2", "avx", "avx2", "fma", "bmi2")
                   or f.startswith("avx512")]
    try:
        interp_variant = native.interp_variant() if native.available() else None
    except Exception as e:  # noqa: BLE001 - a placeholder may fail; the header says so
        interp_variant = f"error: {e}"
    return {
        "host": platform.node(),
        "cpu": cpu.get("model"),
        "cpu_family": cpu.get("family"),
        "cpu_model": cpu.get("model_number"),
        "cpu_mhz": cpu.get("mhz"),
        "cpu_flags_simd": interesting,
        "cpu_flags": flags,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cffi": cffi.__version__,
        "deap": peer_deap.version(),
        "cgps": __version__,
        "git": _git_commit(),
        "native_module": native.available(),
        "targets": {t: native.target_supported(t) for t in native.TARGETS},
        "interp_variant": interp_variant,
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }




def time_interleaved(calls: Sequence[Callable[[], object]], repeats: int, sample_s: float,
                     per: Sequence[int] | None = None) -> list[dict[str, Any]]:
    """Median seconds of one call of each ``calls[i]`` (divided by ``per[i]``).

    The calls take turns: each round takes one sample of every call, so a
    burst of load on this shared machine hits all of them alike rather than
    whichever happened to run then.  A sample loops its call enough times to
    last about ``sample_s``; garbage collection is off while samples run (as
    in timeit).
    """
    per = list(per) if per is not None else [1] * len(calls)
    loops = []
    for call in calls:  # the first call is also the warm-up
        t0 = time.perf_counter()
        call()
        first = time.perf_counter() - t0
        loops.append(max(1, int(math.ceil(sample_s / max(first, 1e-9)))))
    samples: list[list[float]] = [[] for _ in calls]
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            for i, call in enumerate(calls):
                n = loops[i]
                t0 = time.perf_counter()
                for _ in range(n):
                    call()
                samples[i].append((time.perf_counter() - t0) / (n * per[i]))
    finally:
        if enabled:
            gc.enable()
    return [{"median_s": float(np.median(s)), "samples_s": s, "loops": n, "repeats": repeats}
            for s, n in zip(samples, loops)]



def rates(t: dict, ops: int) -> dict[str, Any]:
    """Per-op figures of one ``time_interleaved`` result for calls of ``ops`` instructions x cases."""
    med = t["median_s"]
    q25, q75 = np.percentile(t["samples_s"], [25, 75])
    return {"call_s": med, "ns_per_op": med / ops * 1e9, "gops": ops / med / 1e9,
            "spread": float((q75 - q25) / med),
            "samples_ns_per_op": [s / ops * 1e9 for s in t["samples_s"]],
            "repeats": t["repeats"], "loops": t["loops"]}


