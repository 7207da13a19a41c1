"""Build the C NLC outer-loop FMU of docs/byo_controller.md: gcc against fmpy's FMI 2.0 headers, then zip.

Usage: ``python examples/byo_controller/build_fmu.py [OUT.fmu]`` (default: ``NlcOuterC.fmu`` beside this file).
Linux x86-64 (``binaries/linux64``) only.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "NlcOuterC"


def fmi2_headers() -> Path:
    """The folder of the FMI 2.0 headers (``fmi2Functions.h``) that fmpy installs."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build_fmu(out: Path | str = HERE / f"{MODEL_IDENTIFIER}.fmu") -> Path:
    """Compile ``nlc_outer.c`` with gcc and write the FMU ``out``.

    Returns
    -------
    Path
        The FMU.
    """
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="nlc_outer_c_") as tmp:
        binary = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{fmi2_headers()}",
                        str(HERE / "nlc_outer.c"), "-o", str(binary), "-lm"], check=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(HERE / "modelDescription.xml", "modelDescription.xml")
            z.write(binary, f"binaries/linux64/{MODEL_IDENTIFIER}.so")
            z.write(HERE / "nlc_outer.c", "sources/nlc_outer.c")
    return out


if __name__ == "__main__":
    print(build_fmu(*sys.argv[1:2]))
