"""The compiled closed loop (numba): one function per control period and per run, for one run or a batch.

:mod:`~msbs_core.kernel.loop` holds the compiled functions, :mod:`~msbs_core.kernel.pack` packs the reference
components into their arrays, :mod:`~msbs_core.kernel.compiled` loads them (compile once, cached on disk; the
Python reference when numba is missing).  Packing, exactness and what is compiled: ``docs/kernel.md``.
"""
