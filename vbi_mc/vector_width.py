"""512-bit vectors for the compiled kernels on CPUs with AVX-512.

LLVM tunes most AVX-512 CPUs to prefer 256-bit vectors, so the kernel's 64-lane tiles
(`vbi_mc.solve.kernel`; 64 lanes where this sets 512-bit vectors, 32 otherwise:
`vbi_mc.solve.kernel.lanes.WIDE`) were packed into 256-bit registers; on this project's 2-core
Xeon the step ran about 10-15 % faster with 512-bit ones (``make bench``, and the notes in the
README). Numba fixes its target's CPU features when the first compiled function of a process is
defined, so `vbi_mc/__init__.py` imports this module before anything that uses numba. It changes
only the vector width LLVM chooses (no fast-math: results stay exact to the operation order), and
does nothing when the features were chosen already (``NUMBA_CPU_FEATURES`` or
``numba.config.CPU_FEATURES``), when the CPU has no AVX-512, or with ``VBI_MC_VECTOR_BITS=256``.
"""

from __future__ import annotations

import os


def prefer_512_bit_vectors():
    """Set numba's CPU features to the host's without LLVM's 256-bit preference; True if set."""
    import numba

    if os.environ.get("VBI_MC_VECTOR_BITS", "").strip() == "256":
        return False
    if numba.config.CPU_FEATURES or os.environ.get("NUMBA_CPU_FEATURES"):
        return False
    import llvmlite.binding as llvm

    features = llvm.get_host_cpu_features()
    if not features.get("avx512f", False):
        return False
    numba.config.CPU_FEATURES = features.flatten() + ",-prefer-256-bit"
    return True


PREFERRED = prefer_512_bit_vectors()
