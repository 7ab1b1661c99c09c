"""Generate C for a compiled stack's function, build it with the system C compiler, load it back.

Libraries are cached by a hash of what they are built from — the CasADi function's
serialisation (which depends on the spec, the compile options and the library
versions), the C compiler and its flags — never by file name alone. A loaded
library is checked against the CasADi function on a random input before use.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sysconfig
from pathlib import Path

import casadi as ca
import numpy as np

from lexstack.dsl.errors import LexstackError

CFLAGS = ["-O2", "-fPIC", "-shared", "-fno-math-errno"]


class CodegenError(LexstackError, RuntimeError):
    """C generation, compilation or loading failed."""


def cache_dir() -> Path:
    base = os.environ.get("LEXSTACK_CACHE")
    root = Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lexstack"
    return root / "codegen"


def c_compiler() -> str:
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    exe = cc.split()[0]
    if shutil.which(exe) is None:
        for alt in ("cc", "gcc", "clang"):
            if shutil.which(alt):
                return alt
        raise CodegenError("no C compiler found (set CC)")
    return exe


def _compiler_version(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout.splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError):
        return cc


def build_key(function: ca.Function) -> str:
    cc = c_compiler()
    h = hashlib.sha256()
    h.update(function.serialize().encode())
    h.update(ca.__version__.encode())
    h.update(_compiler_version(cc).encode())
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()


def build_library(function: ca.Function, directory: Path | None = None) -> Path:
    """Generate and compile ``function`` (cached); returns the shared library path."""
    key = build_key(function)
    d = (directory or cache_dir()) / key[:24]
    lib = d / f"lib{function.name()}.so"
    if lib.exists():
        return lib
    d.mkdir(parents=True, exist_ok=True)
    cname = f"{function.name()}.c"
    gen = ca.CodeGenerator(cname, {"with_header": False, "mex": False})
    gen.add(function)
    tmp_dir = d / "src"
    tmp_dir.mkdir(exist_ok=True)
    gen.generate(str(tmp_dir) + os.sep)
    cc = c_compiler()
    tmp_lib = d / f".{lib.name}.{os.getpid()}.tmp"
    cmd = [cc, *CFLAGS, str(tmp_dir / cname), "-o", str(tmp_lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CodegenError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    tmp_lib.replace(lib)
    (d / "key.txt").write_text(key + "\n", encoding="utf-8")
    return lib


def load_library(lib: Path, name: str, reference: ca.Function | None = None) -> ca.Function | None:
    """Load a generated function; None if the file is gone. With ``reference``, verify it."""
    if not Path(lib).exists():
        return None
    f = ca.external(name, str(lib))
    if reference is not None:
        rng = np.random.default_rng(0)
        args = [rng.normal(size=reference.sparsity_in(i).shape) for i in range(reference.n_in())]
        a, b = (np.concatenate([np.asarray(o).ravel() for o in g.call(args)] or [np.zeros(0)])
                for g in (reference, f))
        ok = a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-9, equal_nan=True)
        if not ok:
            raise CodegenError(f"generated library {lib} disagrees with its CasADi function")
    return f


def codegen_stack(stack) -> Path:
    """Replace a CompiledStack's flat function by its compiled C version; returns the library path."""
    lib = build_library(stack.flat)
    f = load_library(lib, stack.flat.name(), reference=stack.flat)
    stack.flat = f
    stack.codegen_library = str(lib)
    stack._evaluator = None
    return lib
