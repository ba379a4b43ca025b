"""Loading the compiled loop: numba compiles :mod:`msbs_core.kernel.loop` once and caches it on disk
(``cache=True``, ``__pycache__`` beside the module or ``NUMBA_CACHE_DIR``); a first compile says so on one
line, a machine without numba falls back to the Python reference with one warning line."""
from __future__ import annotations

import functools
import gc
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
    # numba's import leaves ~80,000 long-lived objects that every full garbage collection would walk again
    # (about 100 ms each on this machine: a pause no realtime node can take); move what exists now out of the
    # collector's reach (objects still die by reference counting)
    gc.freeze()
    return loop


def cache_folders() -> list[Path]:
    """Where numba keeps the compiled loop: only ``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the
    module or, where that is not writable, the user's cache folder (numba's own order)."""
    if os.environ.get('NUMBA_CACHE_DIR'):
        return [Path(os.environ['NUMBA_CACHE_DIR'])]
    here = Path(__file__).resolve().parent
    return [here / '__pycache__', Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'numba']


def is_cached(function: str) -> bool:
    """Whether numba's on-disk index of ``loop.<function>`` exists and is newer than ``loop.py`` (numba keys its
    cache on the source file's time stamp: an older index is stale and the function compiles again)."""
    source = Path(__file__).resolve().parent / 'loop.py'
    stamp = source.stat().st_mtime if source.exists() else 0.0
    pattern = f'loop.{function}-*.nbi'
    return any(index.stat().st_mtime >= stamp for folder in cache_folders() if folder.is_dir()
               for index in folder.rglob(pattern))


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
