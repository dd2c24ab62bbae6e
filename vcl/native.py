"""A CasADi function as native code: C from CasADi's code generator, built by the system's C
compiler, cached on disk, used only where it gives the same numbers to the last bit.

CasADi's virtual machine evaluates a DC motor + PID period (50 RK4 steps, some 12,000
instructions) in about 48 us; the same function compiled with ``cc -O1`` takes about 14 us
(`vcl bench --engine` measures both). The build takes seconds (3.3 s for that period), so it
runs in a background thread at low priority, and only for the structures a class shares
(`vcl.compile.StepProgram`, `NATIVE_FROM` sessions in one batch): the virtual machine serves
them until the library is loaded.

The generated C does the virtual machine's operations in its order, in IEEE double precision
(no ``-ffast-math``, no contraction into fused multiply-adds: `FLAGS`), so the results are the
same bits. That is checked, not assumed: a library whose outputs differ from the virtual
machine's on any probe argument is not used, and the lab keeps the virtual machine for that
function. `vcl replay` therefore reproduces a run whichever of the
two computed it.

Libraries are cached by the hash of their source, compiler and flags (``VCL_CACHE_DIR``,
default ``~/.cache/vcl``), so a restarted server or a second worker loads one in milliseconds.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["NativeConfig", "configure", "config", "build", "FLAGS"]

log = logging.getLogger("vcl.native")

#: Flags of every build: -O1 builds a DC motor period in a third of -O2's time and runs as
#: fast (measured: 14.4 vs 14.7 us); no -ffast-math and no contraction of a * b + c into a fused
#: multiply-add (GCC's default where the target has one, as -march=native may give), either
#: of which would change the results' bits.
FLAGS = ("-O1", "-shared", "-fPIC", "-fno-fast-math", "-ffp-contract=off")

#: Seconds a build may take before it is given up (the virtual machine then stays).
TIMEOUT = 120.0


@dataclass(frozen=True)
class NativeConfig:
    """Whether functions are built as native code, with which compiler, cached where."""

    enabled: bool = False
    compiler: str | None = None
    cache: Path = Path("~/.cache/vcl").expanduser()


_config = NativeConfig()


def configure(enabled: bool, cache: Path | None = None) -> NativeConfig:
    """Turn native builds on or off (the server's ``native_code`` setting). On needs a C
    compiler: ``$CC``, else ``cc`` or ``gcc`` on the PATH; without one they stay off."""
    global _config
    cc = shutil.which(os.environ.get("CC", "")) or shutil.which("cc") or shutil.which("gcc")
    if enabled and cc is None:
        log.info("no C compiler found: the engine's functions stay in CasADi's virtual machine")
    _config = NativeConfig(enabled and cc is not None, cc,
                           (cache or NativeConfig.cache).expanduser())
    return _config


def config() -> NativeConfig:
    return _config


def build(fn: ca.Function, probes: int = 4) -> ca.Function | None:
    """``fn`` as native code, or None: builds off, no compiler, a build that failed, or results
    that differ from the virtual machine's in any bit on ``probes`` seeded arguments."""
    cfg = _config
    if not cfg.enabled or cfg.compiler is None:
        return None
    if fn.class_name() == "External":  # native already
        return fn
    name = fn.name()
    try:
        # A function that calls back into Python (a module's callback) has no C to generate.
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(fn)
        source = gen.dump()
        digest = hashlib.sha256("\0".join([source, cfg.compiler, *FLAGS, ca.__version__])
                                .encode()).hexdigest()[:32]
        # The library's symbols are named after its digest: every structure's period is
        # called "recorded50", and two libraries loaded into one process must not share a name.
        symbol = f"vcl_{digest}"
        source = re.sub(rf"\b{re.escape(name)}(?![0-9])", symbol, source)
        folder = cfg.cache / "native"
        lib = folder / f"{symbol}.so"
        if not lib.exists():
            folder.mkdir(parents=True, exist_ok=True)
            _compile(cfg.compiler, source, lib)
        native = ca.external(symbol, str(lib))
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        log.warning("native build of %s failed (%s): it stays in CasADi's virtual machine",
                    name, exc)
        return None
    if not _same_bits(fn, native, probes):
        log.warning("native %s differs from CasADi's virtual machine: not used", name)
        return None
    return native


def _compile(cc: str, source: str, lib: Path) -> None:
    """Build ``source`` into ``lib``: into a file of this process first, then renamed, so that
    two workers building the same library never load a half-written one."""
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        c_file, out = Path(tmp) / "f.c", Path(tmp) / "f.so"
        c_file.write_text(source)
        subprocess.run([cc, *FLAGS, "-o", str(out), str(c_file)], check=True,
                       capture_output=True, timeout=TIMEOUT)
        os.replace(out, lib)


def _same_bits(vm: ca.Function, native: ca.Function, probes: int) -> bool:
    """Whether both give the same bits (NaN where NaN) on seeded arguments of a few scales."""
    rng = np.random.default_rng(0)
    for i in range(probes):
        args = [ca.DM(vm.sparsity_in(j), rng.normal(scale=10.0 ** (i - 1), size=vm.nnz_in(j)))
                for j in range(vm.n_in())]
        a, b = vm.call(args), native.call(args)
        if not all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
                   for x, y in zip(a, b, strict=True)):
            return False
    return True
