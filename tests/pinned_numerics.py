"""Pinned numerics: one floating-point path for every x86-64 CPU, for the bit-for-bit reference guard.

The last bits of a closed-loop run depend on which kernels the numerical libraries pick for the CPU at
load time: OpenBLAS's core type (SkylakeX, Haswell, Zen, ...: another summation order in ``dot`` and
``gemv``), numpy's SIMD dispatch (AVX-512, AVX2) and glibc libm's FMA variants of ``sin``, ``cos``,
``exp``, ``atan``... Each of them honours an environment variable read when the process starts:

========================== ===================================================================
``OPENBLAS_CORETYPE``      ``Prescott``: the SSE3 kernels, which every x86-64 CPU runs
``OPENBLAS_NUM_THREADS``   ``1``: no split of a product between threads
``NPY_DISABLE_CPU_FEATURES`` every dispatched feature above numpy's baseline that this CPU has
                           (numpy refuses to disable one the CPU lacks)
``GLIBC_TUNABLES``         ``glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX512F``: libm's SSE2 variants
========================== ===================================================================

With these set, the same package versions, Python and glibc compute the same bits on any x86-64 CPU
(AVX-512, AVX2 only, or neither): :class:`PinnedWorker` runs scenarios in a child process started
so. The fingerprint of what the pin does not cover (:func:`fingerprint`: the numerical packages,
Python's minor version, the C library, the machine architecture) is recorded beside the references;
where it differs, the guard skips naming the difference.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The libraries whose arithmetic the recorded CSVs depend on.
NUMERIC_PACKAGES = ("numpy", "scipy", "control", "osqp")

#: The pinned settings other than numpy's (which depend on the CPU: :func:`pinned_env`).
PINNED = {
    "OPENBLAS_CORETYPE": "Prescott",
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX512F",
}

#: Every variable of the environment that changes the numerics: cleared before the pinned values are set.
NUMERIC_ENV = (
    "OPENBLAS_CORETYPE",
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "GLIBC_TUNABLES",
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
    "OPENBLAS_L2_SIZE",
    "OPENBLAS_VERBOSE",
)


def fingerprint() -> dict:
    """What the pinned references depend on besides the pinned environment.

    Returns
    -------
    dict
        ``packages`` (versions of :data:`NUMERIC_PACKAGES`), ``python`` (``"3.11"``), ``libc``
        (``"glibc 2.36"``) and ``machine`` (``"x86_64"``).
    """
    libc, libc_version = platform.libc_ver()
    return {
        "packages": {name: version(name) for name in NUMERIC_PACKAGES},
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "libc": f"{libc} {libc_version}".strip(),
        "machine": platform.machine(),
    }


def fingerprint_difference(recorded: dict, current: dict) -> str:
    """One line naming each field in which ``current`` differs from ``recorded`` (``""`` when equal)."""
    parts = []
    for key in sorted(set(recorded) | set(current)):
        if recorded.get(key) != current.get(key):
            parts.append(f"{key} {current.get(key)!r} (recorded with {recorded.get(key)!r})")
    return "; ".join(parts)


def cpu_dispatch_features(env: dict[str, str]) -> list[str]:
    """numpy's dispatched CPU features that this CPU has, asked of a child with numpy's choice untouched."""
    probe = (
        "import json, numpy._core._multiarray_umath as m; print(json.dumps([f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def pinned_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with every numerics variable set to the pin."""
    env = {k: v for k, v in (os.environ if base is None else base).items() if k not in NUMERIC_ENV}
    env.update(PINNED)
    features = cpu_dispatch_features(env)
    if features:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(features)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


class PinnedWorker:
    """A child interpreter with the pinned numerics that runs reference cases on request.

    One child serves a whole test module (one interpreter start, the FMUs loaded as needed); each
    request is one line of JSON on its stdin, each answer one line on its stdout.

    Parameters
    ----------
    fmu_dir : Path or None
        The built FMUs, for cases in ``fmu`` mode.
    """

    def __init__(self, fmu_dir: Path | None):
        self.fmu_dir = fmu_dir
        self.proc: subprocess.Popen | None = None

    def case(self, name: str, mode: str, ordering: str = "gauss-seidel") -> dict:
        """``{"sha256": ..., "kept": [...]}`` of the capped scenario ``name`` (see tests/test_reference_csv.py)."""
        if self.proc is None:
            self.proc = subprocess.Popen(
                [sys.executable, str(ROOT / "tests" / "test_reference_csv.py"), "serve"],
                cwd=ROOT,
                env=pinned_env(),
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
        assert self.proc.stdin is not None and self.proc.stdout is not None
        request = {"name": name, "mode": mode, "ordering": ordering, "fmu_dir": str(self.fmu_dir) if self.fmu_dir else None}
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the pinned-numerics child ended (exit {self.proc.wait()}) on {request}")
        answer = json.loads(line)
        if "error" in answer:
            raise RuntimeError(f"{name} ({mode}, {ordering}) in the pinned-numerics child: {answer['error']}")
        return answer

    def close(self) -> None:
        """End the child."""
        if self.proc is not None:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
            self.proc.wait(timeout=60)
            self.proc = None


def digest(text: str) -> str:
    """SHA-256 of a CSV text."""
    return hashlib.sha256(text.encode()).hexdigest()
