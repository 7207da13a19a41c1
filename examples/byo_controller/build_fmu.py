"""Build the C NLC outer-loop FMU of docs/byo_controller.md: gcc against fmpy's FMI headers, then zip.

Usage: ``python examples/byo_controller/build_fmu.py [OUT.fmu [2.0|3.0]]`` (default: ``NlcOuterC.fmu``, FMI 2.0,
beside this file). Linux x86-64 only.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 and 3.0 headers (``fmi2Functions.h``, ``fmi3Functions.h``) that fmpy installs."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


#: Per FMI version: model identifier, source file, model description.
VARIANTS = {
    "2.0": ("NlcOuterC", "nlc_outer.c", "modelDescription.xml"),
    "3.0": ("NlcOuterC3", "nlc_outer_fmi3.c", "modelDescription_fmi3.xml"),
}


def build_fmu(out: Path | str | None = None, fmi_version: str = "2.0") -> Path:
    """Compile the example for ``fmi_version`` ("2.0" or "3.0") with gcc and write the FMU ``out``
    (default: ``<model identifier>.fmu`` beside this file).

    Returns
    -------
    Path
        The FMU.
    """
    identifier, source, description = VARIANTS[fmi_version]
    out = Path(out) if out is not None else HERE / f"{identifier}.fmu"
    platform = "linux64" if fmi_version == "2.0" else "x86_64-linux"
    with tempfile.TemporaryDirectory(prefix="nlc_outer_c_") as tmp:
        binary = Path(tmp) / f"{identifier}.so"
        subprocess.run(
            [
                "gcc",
                "-shared",
                "-fPIC",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                f"-I{fmi_headers()}",
                str(HERE / source),
                "-o",
                str(binary),
                "-lm",
            ],
            check=True,
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(HERE / description, "modelDescription.xml")
            z.write(binary, f"binaries/{platform}/{identifier}.so")
            for name in (source, "nlc_law.h"):
                z.write(HERE / name, f"sources/{name}")
    return out


if __name__ == "__main__":
    print(build_fmu(*sys.argv[1:3]))
