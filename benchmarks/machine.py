"""What a benchmark's figures were measured on: printed first by every benchmark, so a figure can be reproduced.

The numba kernels are compiled for the host CPU (`numba` targets `llvmlite`'s host CPU name with
all its features), so the CPU model and its vector extensions belong with every figure, as do the
versions of the compilers and the load average (other work on the same cores).
"""

from __future__ import annotations

import os
import platform
import time
from importlib import metadata

#: The CPU flags that change what the compiled kernels can use.
FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512vl")
#: The packages whose versions change the figures.
PACKAGES = ("numpy", "numba", "llvmlite", "pin", "viser")


def cpu_model() -> tuple[str, tuple[str, ...]]:
    """(model name, the FLAGS it has) from /proc/cpuinfo ('' and () where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            text = f.read()
    except OSError:
        return platform.processor(), ()
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    flags = set(fields.get("flags", "").split())
    return fields.get("model name", ""), tuple(f for f in FLAGS if f in flags)


def compile_target() -> str:
    """The CPU numba compiles the kernels for (NUMBA_CPU_NAME, else llvmlite's host CPU)."""
    try:
        import llvmlite.binding as llvm

        return os.environ.get("NUMBA_CPU_NAME") or llvm.get_host_cpu_name()
    except Exception as exc:  # a benchmark still runs without it
        return f"unknown ({type(exc).__name__})"


def versions() -> str:
    """'numpy 2.4.6, numba 0.68.1, …' for the PACKAGES installed."""
    found = []
    for name in PACKAGES:
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            continue
    return ", ".join(found)


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def machine_lines() -> list[str]:
    """The machine, its compilers and its load, as the lines a benchmark prints first."""
    model, flags = cpu_model()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return [
        f"machine: {model or 'unknown CPU'} ({', '.join(flags) or 'no listed vector flags'}), {cores()} cores,"
        f" numba target {compile_target()}",
        f"software: Python {platform.python_version()}, {versions()}",
        f"when: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load average (1, 5, 15 min): {load}",
    ]


def print_machine() -> None:
    """Print machine_lines()."""
    for line in machine_lines():
        print(line)
    print()
