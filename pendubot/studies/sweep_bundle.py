"""A sweep's bundle: every file its runs read, as bytes, for workers without a shared file system.

The scenario files (the bases and every file their ``extends`` chains name), the user metric
modules and, in ``fmu`` mode, the built FMUs; :func:`pendubot.studies.runner.materialise`
writes a bundle out on each worker host.
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.scenario import load_scenario

if TYPE_CHECKING:
    from .sweep_spec import Job


def _chain(paths: Iterable[Path]) -> list[Path]:
    """The scenario files ``paths`` and every file their ``extends`` chains name."""
    found: list[Path] = []
    stack = [Path(p).resolve() for p in paths]
    while stack:
        current = stack.pop()
        if current in found or not current.exists():
            continue
        found.append(current)
        try:
            parent = tomllib.loads(current.read_text(encoding="utf-8")).get("extends")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError):
            parent = None
        if isinstance(parent, str):
            stack.append((current.parent / parent).resolve())
    return found


def scenario_files(scenarios: dict[str, Path]) -> tuple[dict[str, str], dict[str, str]]:
    """Text of every scenario file the bases read, by path relative to their common folder, and each base's path."""
    files = _chain(scenarios.values())
    root = Path(os.path.commonpath([str(p.parent) for p in files]))
    texts = {p.relative_to(root).as_posix(): p.read_text(encoding="utf-8") for p in files}
    bases = {key: Path(p).resolve().relative_to(root).as_posix() for key, p in scenarios.items()}
    return texts, bases


def make_bundle(job: Job, fmu_dir: Path | None) -> dict:
    """What every worker needs, as bytes (no shared file system): scenario files, user metric modules, FMUs.

    In ``fmu`` mode the FMUs of the bases' nodes and of :attr:`Job.fmu_types` are built here (when not
    current) and shipped: the pythonfmu FMUs, or with :attr:`Job.fmu_kind` ``"c"`` the C twins (FMI 2.0,
    this machine's binary only); the bundle's ``hash`` keys the workers' local copies.
    """
    files, bases = scenario_files(job.scenarios)
    modules = {name: p.read_bytes() for name, p in job.modules.items()}
    fmus: dict[str, bytes] = {}
    if job.mode == "fmu":
        if fmu_dir is None:
            raise ValueError("fmu mode: make_bundle needs the folder to build the FMUs in")
        types = set(job.fmu_types)
        for path in job.scenarios.values():
            types |= {n.fmu for n in load_scenario(path).nodes.values()}
        if job.fmu_kind == "c":
            from pendubot_fmu.fmi.cbuild import build as build_c

            built = build_c(fmu_dir, types=sorted(types), windows=False, versions=("2.0",))
        else:
            from pendubot_fmu.fmi.build import build

            built = build(fmu_dir, types=sorted(types))
        for path in built:
            fmus[path.name] = path.read_bytes()
    digest = hashlib.sha256(json.dumps([files, bases], sort_keys=True).encode())
    for kind, blobs in (("fmus", fmus), ("modules", modules)):
        for name in sorted(blobs):
            digest.update(f"{kind}/{name}".encode() + b"\0" + blobs[name])
    return {"scenario_files": files, "bases": bases, "modules": modules, "fmus": fmus, "hash": digest.hexdigest()[:16]}
