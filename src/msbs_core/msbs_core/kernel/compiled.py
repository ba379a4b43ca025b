"""Loading the compiled loop: numba compiles :mod:`msbs_core.kernel.loop` once and caches it on disk
(``cache=True``, ``__pycache__`` beside the module or ``NUMBA_CACHE_DIR``); a first compile says so on one
line, a machine without numba falls back to the Python reference with one warning line."""
from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from types import ModuleType

#: the engine names: the compiled closed loop and the Python reference it equals
ENGINES = ('kernel', 'python')


@functools.cache
def loop_module() -> ModuleType | None:
    """:mod:`msbs_core.kernel.loop`, or None (one warning line on stderr) when numba cannot be imported."""
    try:
        from msbs_core.kernel import loop
    except ImportError as exc:
        print(f'msbs: the compiled kernel is not available ({exc}); running the Python reference engine',
              file=sys.stderr)
        return None
    return loop


def cache_folders() -> list[Path]:
    """Where numba keeps the compiled loop: ``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside it."""
    here = Path(__file__).resolve().parent
    folders = [here / '__pycache__']
    if os.environ.get('NUMBA_CACHE_DIR'):
        folders.insert(0, Path(os.environ['NUMBA_CACHE_DIR']))
    return folders


def is_cached(function: str) -> bool:
    """Whether numba's on-disk index of ``loop.<function>`` exists (then no compile is needed)."""
    pattern = f'loop.{function}-*.nbi'
    return any(any(folder.rglob(pattern)) for folder in cache_folders() if folder.is_dir())


@functools.cache
def announce(function: str) -> None:
    """Say on one stderr line that ``function`` is being compiled, once per process, if it is not cached yet."""
    if not is_cached(function):
        print(f'msbs: compiling the closed-loop kernel ({function}; once, cached on disk) ...', file=sys.stderr,
              flush=True)


def resolve(engine: str) -> str:
    """``engine`` checked ('kernel' or 'python'); 'kernel' becomes 'python' when numba is missing."""
    if engine not in ENGINES:
        from msbs_core.errors import InputError
        raise InputError(f"engine: expected 'kernel' or 'python', got {engine!r}")
    if engine == 'kernel' and loop_module() is None:
        return 'python'
    return engine
