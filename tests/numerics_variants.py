"""Run the ``numerics`` tier as it runs on other x86-64 CPUs: ``make test-numerics`` (also part of ``make test``).

The closed-loop verdicts and the reference guard are the tests whose outcome could depend on the last
bits of the arithmetic, and those bits depend on the kernels the libraries pick for the CPU. Each
setting below makes this machine compute as another CPU class does (numpy's dispatch, OpenBLAS's core
type, glibc libm's variants, all read when a process starts), and the tier runs once per setting, in
a fresh pytest process:

========== ========================================================== ================================
setting    as on                                                      variables
========== ========================================================== ================================
``avx2``   a CPU with AVX2 and FMA but no AVX-512 (AMD EPYC, Zen 2-4) numpy without X86_V4 and the
                                                                      AVX512 groups; OpenBLAS ``Zen``
``sse4``   a CPU without AVX2 (x86-64-v2)                             numpy without X86_V3 and up;
                                                                      OpenBLAS ``Nehalem``; libm
                                                                      without AVX2/FMA
========== ========================================================== ================================

numpy refuses to be told to disable a feature the CPU lacks, so each setting disables only the
requested features this CPU has. Extra arguments go to pytest (e.g. ``-x``, ``-k nlc``).
Exit status: 0 when every setting passed, else the first failing setting's.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from pinned_numerics import NUMERIC_ENV, cpu_dispatch_features  # noqa: E402

#: name -> (numpy features to disable where present, other variables)
SETTINGS: dict[str, tuple[tuple[str, ...], dict[str, str]]] = {
    "avx2": (("X86_V4", "AVX512_ICL", "AVX512_SPR", "AVX512F", "AVX512_SKX"), {"OPENBLAS_CORETYPE": "Zen"}),
    "sse4": (
        ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR", "AVX2", "FMA3", "AVX512F", "AVX512_SKX"),
        {"OPENBLAS_CORETYPE": "Nehalem", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX512F"},
    ),
}


def variant_env(name: str) -> dict[str, str]:
    """This process's environment with the numerics variables of setting ``name`` (and no others)."""
    disable, extra = SETTINGS[name]
    env = {k: v for k, v in os.environ.items() if k not in NUMERIC_ENV}
    present = set(cpu_dispatch_features(env))
    env.update(extra)
    chosen = [f for f in disable if f in present]
    if chosen:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(chosen)
    return env


def main(argv: list[str]) -> int:
    status = 0
    for name in SETTINGS:
        env = variant_env(name)
        shown = " ".join(f"{k}={env[k]!r}" for k in NUMERIC_ENV if k in env)
        print(f"numerics setting '{name}': {shown}", flush=True)
        rc = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-m", "numerics", "-p", "no:cacheprovider", *argv], cwd=ROOT, env=env
        ).returncode
        print(f"numerics setting '{name}': pytest exit {rc}", flush=True)
        status = status or rc
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
