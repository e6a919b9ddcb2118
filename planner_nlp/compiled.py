"""The real-time SQP's CasADi functions as C: generated, compiled once, cached on disk.

:func:`compiled` writes the functions' C code (``casadi.CodeGenerator``), compiles it with
the system C compiler into a shared library named by a hash of the code, the compiler and
its flags, and loads the functions from it (``casadi.external``). The library lives in
``planner_nlp/`` under the project's cache directory (:func:`nearlimit.data_files.cache_directory`),
so a process builds it once per version of the functions and every later process loads it.
It is compiled into a temporary file renamed over the final name, so processes that compile
the same library at once (sweep workers) never load half a file.

Without a C compiler, or when compiling fails, the functions run on CasADi's virtual
machine, with one warning: the same values, slower (measured: the double integrator's
``qp_data`` 9 us compiled, 140 us on the virtual machine; README "planner_nlp").
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from nearlimit.data_files import cache_directory

logger = logging.getLogger(__name__)

# -O1: the double integrator's qp_data (34 000 instructions) in 8.9 us, compiled in 9.4 s;
# -O0 compiles in 4.4 s but runs in 45 us, -O2 in 25 s for 13 us (measured, medians).
COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")


def c_compiler() -> str | None:
    """The system C compiler (gcc, else cc), or None."""
    return shutil.which("gcc") or shutil.which("cc")


@functools.cache
def _warn_virtual_machine(reason: str) -> None:
    """Say once per process and reason that the SQP's functions run on the virtual machine."""
    logger.warning(
        "planner_nlp: %s; the real-time SQP's functions run on CasADi's virtual machine, "
        "slower than compiled (README planner_nlp)",
        reason,
    )


def compiled(name: str, functions: tuple[ca.Function, ...]) -> dict[str, ca.Function]:
    """``functions`` by name, loaded from a compiled library (module docstring), or the
    functions themselves when no library can be built."""
    compiler = c_compiler()
    if compiler is None:
        _warn_virtual_machine("no C compiler (gcc or cc) found")
        return {f.name(): f for f in functions}
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for function in functions:
        generator.add(function)
    source = generator.dump()
    key = hashlib.sha256(
        "\n".join([source, compiler, *COMPILER_FLAGS, ca.__version__]).encode()
    ).hexdigest()[:16]
    library = cache_directory() / "planner_nlp" / f"{name}_{key}.so"
    if not library.is_file():
        try:
            _compile(source, compiler, library)
        except (OSError, subprocess.CalledProcessError) as err:
            _warn_virtual_machine(f"compiling {library.name} failed ({err})")
            return {f.name(): f for f in functions}
    return {f.name(): ca.external(f.name(), str(library)) for f in functions}


def _compile(source: str, compiler: str, library: Path) -> None:
    """C source to ``library``, through a temporary file in the same directory."""
    library.parent.mkdir(parents=True, exist_ok=True)
    logger.info("planner_nlp: compiling %s (once; cached)", library)
    with tempfile.TemporaryDirectory(dir=library.parent) as work:
        c_file = Path(work) / f"{library.stem}.c"
        c_file.write_text(source)
        partial = Path(work) / library.name
        subprocess.run(
            [compiler, *COMPILER_FLAGS, str(c_file), "-o", str(partial), "-lm"],
            check=True,
            capture_output=True,
        )
        os.replace(partial, library)
