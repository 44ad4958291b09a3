"""Compile crawld's kernels ahead of time: `python -m crawld.core.aot [--force]`.

numba.pycc ("pending deprecation" since numba 0.57, shipped in 0.68) compiles the same njit
kernels, with the explicit signatures below, into one extension module needing only numpy:
a daemon using it does not map numba's LLVM (≈ 145 MB of its resident set, docs/benchmarks.md
"Issue 30: daemon memory"). crawld.core.jit picks the module up when it was built from the
current sources (`jit.source_key()`), else falls back to numba's JIT.

The signatures are the types the callers pass (float64 and int64 arrays, Python floats, ints
and bools; as numba's dispatchers record them over the kernel tests). Arrays are declared with
any layout ("A"): a strided view is read correctly. Unlike numba's dispatcher, a pycc function
does not check an array's dtype, so a caller must pass these dtypes (they all build their
arrays with explicit dtypes). Compiled for the host CPU, as numba's JIT compiles: the outputs
are bit-identical to the JIT's (tests/test_aot.py).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

# module -> kernel -> argument types (the return type is what numba infers)
KERNELS = {
    "crawld.core.cpg": {
        "integrate": "f8[:], f8[:], i8, f8, f8, f8, f8, f8[:], f8, f8, f8[:,:], f8[:,:], f8, "
                     "b1, b1, b1, f8[:], b1",
    },
    "crawld.core.tick": {
        "measured_x": "f8[:], f8[:], f8[:], i8[:], f8, f8, f8[:]",
        "crawl_command": "f8[:], f8[:], f8[:], f8[:], i8[:], f8, f8, f8, f8, f8, f8, f8, f8, "
                         "f8[:], f8[:], f8[:], f8[:], f8[:]",
        "crawl_step": "f8[:], f8[:], f8[:], f8[:,:], f8[:,:], f8[:], f8[:], f8[:], f8[:], i8[:], "
                      "f8[:], f8[:], f8[:], f8[:], f8[:], f8[:], f8[:]",
        "limit": "f8[:], f8[:], f8[:], f8[:], f8[:], f8[:]",
        "_compiled_with": "",
    },
    "crawld.core.heading": {
        "_block_sum": "f8[:], i8, i8",
        "_pairwise_sum": "f8[:], i8, i8[:,:], f8[:]",
        "_window_mean": "f8[:], i8, i8, f8[:], i8[:,:], f8[:]",
        "_heading_step": "f8, f8, f8, f8, f8, f8",
        "_sample": "f8, f8, f8, f8[:], f8[:], f8, f8[:], i8, i8, f8[:], i8[:,:], f8[:]",
    },
    "crawld.core.odometry": {
        "_rotation": "f8, f8, f8, f8[:,:]",
        "_step": "f8[:,:,:], f8[:,:,:], f8[:], f8[:], f8[:], f8[:,:], f8[:,:], f8[:]",
    },
    "crawld.robots.nao.contacts": {
        "_frames": "f8[:], i8[:,:], f8[:], f8[:,:,:]",
    },
    "crawld.daemon.percentiles": {
        "_percentiles": "i8[:], i8, i8[:], f8[:], f8[:]",
    },
}


def _compile(key: str) -> None:
    """Build the module for `key` (run with CRAWLD_JIT=numba: the kernels as numba dispatchers)."""
    import importlib

    from numba.core import sigutils
    from numba.pycc import CC

    from crawld.core import jit

    assert jit.MODE == "numba", jit.MODE
    if set(KERNELS) != set(jit.KERNEL_MODULES):
        raise RuntimeError("crawld.core.aot.KERNELS and crawld.core.jit.KERNEL_MODULES differ")
    cc = CC(jit.aot_name(key))
    cc.output_dir = str(jit.aot_dir())
    cc.target_cpu = "host"  # as numba's JIT: the same instructions, the same bits
    cc.verbose = False
    for module, kernels in KERNELS.items():
        mod = importlib.import_module(module)
        for name, args in kernels.items():
            dispatcher = getattr(mod, name)
            argtypes, _ = sigutils.normalize_signature(f"({args})")
            dispatcher.compile(argtypes)  # numba's typing: the return type, and errors early
            sig = dispatcher.overloads[tuple(argtypes)].signature
            cc.export(jit.export_name(module, name), sig)(dispatcher.py_func)
    cc.compile()


def build(force: bool = False) -> tuple[str, bool]:
    """Build the AOT module for the current sources unless present; remove stale ones.
    Returns (its path, whether it was built now). Compiles in a child process with
    CRAWLD_JIT=numba, whatever this process's kernels are."""
    from crawld.core import jit

    key = jit.source_key()
    path = jit.aot_path(key)
    built = False
    if force or not path.is_file():
        jit.aot_dir().mkdir(parents=True, exist_ok=True)
        env = {**os.environ, "CRAWLD_JIT": "numba"}
        subprocess.run([sys.executable, "-c", f"from crawld.core.aot import _compile; "
                        f"_compile({key!r})"], env=env, check=True)
        if not path.is_file():
            raise RuntimeError(f"numba.pycc wrote no {path}")
        built = True
    for old in jit.aot_dir().glob("kernels_*"):
        if old != path:
            old.unlink()  # never loaded (another key), only taking space
    return str(path), built


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crawld.core.aot", description=__doc__.split(
        "\n")[0])
    ap.add_argument("--force", action="store_true", help="rebuild even if current")
    a = ap.parse_args(argv)
    t = time.monotonic()
    path, built = build(a.force)
    print(f"{'built' if built else 'current'}: {path}"
          + (f" ({time.monotonic() - t:.0f} s)" if built else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
