"""The kernels' compiler, chosen once at import by CRAWLD_JIT: ahead-of-time compiled, numba's
`njit`, or plain Python.

numba's compiler, LLVM (llvmlite's libllvmlite.so, 170 MB on disk), is mapped into the process
by `import numba` even when every kernel loads from numba's cache: ≈ 105 MB of the daemon's
resident set (docs/benchmarks.md "Issue 30: daemon memory"). So the kernels are also compiled
ahead of time (crawld.core.aot, `python -m crawld.core.aot`) into one extension module that
needs only numpy; a process that uses it never imports numba.

CRAWLD_JIT (crawld.tools.cli turns `daemon.jit = false` into CRAWLD_JIT=0 before anything
imports crawld.core, so child processes inherit it):
- unset, "1", "auto": the AOT module if one built from the current kernel sources is present,
  else numba's JIT (a stale or missing module is never used, only passed over);
- "aot": the AOT module, and an error naming the build command if it is missing or stale;
- "numba": numba's JIT (what crawld.core.aot itself compiles with);
- "0", "off", "false", "no": the kernels as plain Python: same source, same IEEE arithmetic,
  a slower tick (the figure is in docs/benchmarks.md).

The AOT module is keyed by `source_key()`: a hash of the files that hold kernels (numba's own
cache is keyed per file the same way, and the kernels read no other file's globals), of this
file and crawld.core.aot (the signatures), of the Python ABI, numpy's version and the CPU's
flags (it is compiled for the host CPU, as numba's JIT is).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
from pathlib import Path

_PLAIN = ("0", "off", "false", "no")
_MODES = ("", "1", "auto", "aot", "numba") + _PLAIN
_REQUESTED = os.environ.get("CRAWLD_JIT", "1").strip().lower()
if _REQUESTED not in _MODES:
    raise RuntimeError(f"CRAWLD_JIT = {_REQUESTED!r}: allowed: {', '.join(m for m in _MODES if m)}")

# The modules whose kernels are compiled ahead of time (their signatures: crawld.core.aot).
KERNEL_MODULES = ("crawld.core.cpg", "crawld.core.tick", "crawld.core.heading",
                  "crawld.core.odometry", "crawld.robots.nao.contacts",
                  "crawld.daemon.percentiles")
_PACKAGE = Path(__file__).resolve().parents[1]  # crawld/


def _file(module: str) -> Path:
    return _PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")


def _cpu_flags() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next((line for line in f if line.startswith("flags")), "")
    except OSError:
        return ""


def source_key() -> str:
    """What the AOT module must have been built from to be used (see the module docstring)."""
    import numpy

    h = hashlib.sha256()
    for m in KERNEL_MODULES + ("crawld.core.jit", "crawld.core.aot"):
        h.update(m.encode() + b"\0" + _file(m).read_bytes() + b"\0")
    h.update(importlib.machinery.EXTENSION_SUFFIXES[0].encode())
    h.update(numpy.__version__.encode() + _cpu_flags().encode())
    return h.hexdigest()[:16]


def aot_dir() -> Path:
    """Where the AOT module is built and looked for: CRAWLD_AOT_DIR, else next to the sources."""
    return Path(os.environ.get("CRAWLD_AOT_DIR") or _PACKAGE / "core" / "_aot")


def aot_name(key: str | None = None) -> str:
    return f"kernels_{key or source_key()}"


def aot_path(key: str | None = None) -> Path:
    return aot_dir() / (aot_name(key) + importlib.machinery.EXTENSION_SUFFIXES[0])


def export_name(module: str, name: str) -> str:
    """The AOT module's name for kernel `name` of `module`."""
    return module.replace(".", "_") + "__" + name


def _load_aot():
    key = source_key()
    path = aot_path(key)
    if not path.is_file():
        return None
    loader = importlib.machinery.ExtensionFileLoader(aot_name(key), str(path))
    spec = importlib.util.spec_from_file_location(aot_name(key), path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_AOT = None
if _REQUESTED not in _PLAIN + ("numba",):
    _AOT = _load_aot()
    if _AOT is None and _REQUESTED == "aot":
        raise RuntimeError(f"CRAWLD_JIT = aot: no kernels built from the current sources at "
                           f"{aot_path()}: build them with `python -m crawld.core.aot`")

MODE = "plain" if _REQUESTED in _PLAIN else "aot" if _AOT is not None else "numba"
ENABLED = MODE != "plain"  # compiled kernels (AOT or JIT)


def _plain(f):
    """The function itself, with the two dispatcher attributes crawld uses."""
    f.py_func = f
    f.recompile = lambda: None  # nothing cached, nothing stale
    return f


_DTYPES = {"f8": "float64", "i8": "int64"}


def _guarded(compiled, module: str, name: str):
    """`compiled` behind a check of each array argument's dtype and ndim. A pycc function
    checks neither (it reads the bytes it is given: garbage or a crash, where numba's
    dispatcher would compile another specialization); ≈ 0.1 µs an array. Scalars need none:
    pycc converts them as float() / int() would, or raises TypeError."""
    import re

    import numpy as np

    from crawld.core.aot import KERNELS

    args = re.findall(r"(f8|i8|b1)(\[[:,]*\])?", KERNELS[module][name])
    params = ", ".join(f"a{i}" for i in range(len(args)))
    checks = [f"    if type(a{i}) is not ndarray or a{i}.dtype is not {kind} or a{i}.ndim != "
              f"{dims.count(':')}: _bad({i}, a{i})"
              for i, (kind, dims) in enumerate(args) if dims]
    src = f"def {name}({params}):\n" + "\n".join(checks + [f"    return _k({params})"])

    def bad(i, a):
        kind, dims = args[i]
        raise TypeError(f"{module}.{name}: argument {i} must be a {dims.count(':')}-d "
                        f"{_DTYPES[kind]} numpy array, got {type(a).__name__} "
                        f"{getattr(a, 'dtype', '')}{np.shape(a)}")

    scope = {"ndarray": np.ndarray, "f8": np.dtype(np.float64), "i8": np.dtype(np.int64),
             "_bad": bad, "_k": compiled}
    exec(src, scope)  # a flat function: no loop over the arguments at each call
    f = scope[name]
    f.__module__, f.__doc__ = module, compiled.__doc__
    return f


if MODE == "numba":
    from numba import njit
else:
    def njit(*args, **_options):
        """With the AOT module: its compiled kernel of that name, dtype-checked (a function
        only ever called from other kernels is compiled into them and stays plain Python
        here); else plain."""
        def pick(f):
            if _AOT is not None:
                compiled = getattr(_AOT, export_name(f.__module__, f.__name__), None)
                if compiled is not None:
                    return _guarded(compiled, f.__module__, f.__name__)
            return _plain(f)

        return pick(args[0]) if len(args) == 1 and callable(args[0]) else pick
