"""The package's C kernels (``core/_wwkernel.c``, ``twin/_vbikernel.c``): one loader, one
error table, one switch.

Each kernel is a shared library built by ``setup.py`` beside its module, with an
``*_abi_version`` function. A library that is missing, unloadable or built for another calling
convention (a stale build from before a change of the C source) is not used: the module's
numpy path runs instead, which is also what ``BRIDGE_MODAL_KERNEL=numpy`` asks for.
"""

from __future__ import annotations

import ctypes
import os
import sysconfig
from pathlib import Path
from typing import Callable, Mapping, Sequence

#: What a kernel's negative return code means (both kernels share it).
ERRORS: dict[int, str] = {
    -1: "invalid input (fewer than two nodes, or a singular system)",
    -2: "out of memory",
    -3: "sample points not in ascending order",
}

#: A kernel function: its C name, return type and argument types.
Signature = tuple[str, object, Sequence[object]]


def explain(rc: int) -> str:
    """A kernel's return code in words (a positive code: the step at which a time
    integration diverged, counted from 1)."""
    if rc > 0:
        return f"diverged at step {rc}"
    return ERRORS.get(rc, f"code {rc}")


def check(rc: int, what: str) -> None:
    """Raise RuntimeError naming ``what`` if a kernel call returned ``rc`` ≠ 0."""
    if rc != 0:
        raise RuntimeError(f"{what} in the compiled kernel failed: {explain(rc)} (rc {rc})")


def forced_numpy() -> bool:
    """Whether ``BRIDGE_MODAL_KERNEL=numpy`` asks for the numpy paths."""
    return os.environ.get("BRIDGE_MODAL_KERNEL", "").lower() == "numpy"


def library_path(folder: Path, stem: str) -> Path:
    """Where ``setup.py`` builds kernel ``stem`` in ``folder`` (this interpreter's suffix)."""
    return folder / (stem + str(sysconfig.get_config_var("EXT_SUFFIX")))


def load(lib: Path, abi_symbol: str, abi_version: int,
         functions: Mapping[str, Signature]) -> dict[str, Callable[..., int]] | None:
    """The functions of library ``lib`` (key → its C name, restype, argtypes), or None when
    the numpy path is forced, the library does not load, or its ``abi_symbol()`` is not
    ``abi_version``."""
    if forced_numpy():
        return None
    try:
        dll = ctypes.CDLL(str(lib))
        version = getattr(dll, abi_symbol)
    except (OSError, AttributeError):
        return None
    version.restype = ctypes.c_int       # (int or int64_t in C: the low word either way)
    if version() != abi_version:
        return None
    out: dict[str, Callable[..., int]] = {}
    for key, (name, restype, argtypes) in functions.items():
        try:
            fn = getattr(dll, name)
        except AttributeError:
            return None
        fn.restype = restype
        fn.argtypes = list(argtypes)
        out[key] = fn
    return out
