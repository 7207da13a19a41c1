"""Co-simulation speed: the NLC cascade, 60 s simulated, FMU mode and in-process mode side by side.

Prints, for each mode, the best of ``--repeat`` runs: the tick-loop wall time, the real-time
factor (simulated time / wall time) of the loop and of the whole run (loading the FMUs included),
the FMU / in-process wall-time ratio, and the FMI cost per FMU per tick:
``(loop_fmu - loop_inprocess) / (ticks * number of FMUs)``.

Targets: real-time factor >= 100 in FMU mode, ratio <= 2, FMI cost <= 5 us per FMU per tick.

Then the same cascade without the finger touch (an SSP cannot carry it) runs in the fmpy
master with libcosim's ordering (``jacobi``) and in libcosim itself on the exported SSP, the
same FMUs: the fmpy-master / libcosim wall-time ratio. libcosim's time includes its time-series observer of the recorded variables.

Finally the C twins (``pendubot build --kind c``) in the same run: the C-FMU cascade in the fmpy
master against the in-process Python blocks (target: ratio <= 1.0), and libcosim on the SSP of
the C FMUs against the fmpy master with the pythonfmu FMUs (target: libcosim with C FMUs at least
3x faster than the pythonfmu FMU mode). Both ratios are printed in wall time and in CPU time (summed over
the process's threads), the figure a loaded machine barely changes.

Then where libcosim's time goes per macro step, on the same SSP of C FMUs, best of ``--repeat``: libcosim
stepping the components alone (one ``step`` call for the whole run, then ``step`` calls of
:func:`cosim.libcosim.run_libcosim`'s chunk, then one call per step from Python), the same chunks with the
time-series observer of the recorded variables read back after every chunk, and the whole adapter loop
(the rows, the CSV, the limit check): each stage's wall and CPU time per macro step and per FMU.

Usage: ``python benchmarks/cosim_speed.py [--duration 60] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.libcosim import run_libcosim  # noqa: E402
from cosim.master import run  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from cosim.ssp import export_ssp  # noqa: E402
from pendubot_fmu.blocks import BASE_STEP  # noqa: E402
from pendubot_fmu.fmi import cbuild  # noqa: E402
from pendubot_fmu.fmi.build import build  # noqa: E402

#: Steps per libcosim ``step`` call in the adapter (:func:`cosim.libcosim.run_libcosim`'s default).
CHUNK = 200


def derived(tmp: Path, name: str, extra: str = ""):
    """A scenario extending ``nlc_5ms`` with ``extra`` TOML, written into ``tmp``."""
    path = tmp / f"{name}.toml"
    path.write_text(f'extends = "{(ROOT / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()}"\nname = "{name}"\n{extra}')
    return load_scenario(path)


def libcosim_stages(archive: Path, scenario, chunk: int, repeat: int) -> dict[str, tuple[float, float]]:
    """Best (wall, CPU) seconds of each stage of libcosim running ``archive`` for ``scenario.n_ticks + 1`` steps.

    Stages: ``once`` (one ``step`` call), ``chunks`` (calls of ``chunk`` steps), ``single`` (one call per
    step), ``observed`` (the chunks with a time-series observer of ``scenario.record``, every variable read
    back after each chunk, as the adapter does).
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    steps = scenario.n_ticks + 1
    best: dict[str, tuple[float, float]] = {}
    for stage in ("once", "chunks", "single", "observed") * repeat:
        execution = CosimExecution.from_ssp_file(str(archive), step_size=round(BASE_STEP * 1e9))
        reads = []
        if stage == "observed":
            observer = CosimObserver.create_time_series(buffer_size=chunk + 2)
            execution.add_observer(observer=observer)
            index = {info.name.decode(): info.index for info in execution.slave_infos()}
            for port in scenario.record:
                slave = index[port.node]
                ref = next(v.reference for v in execution.slave_variables(slave_index=slave) if v.name.decode() == port.variable)
                real = next(v for v in scenario.nodes[port.node].block_class.outputs if v.name == port.variable).type is float
                observer.start_time_series(
                    slave_index=slave, value_reference=ref, variable_type=CosimVariableType.REAL if real else CosimVariableType.INTEGER
                )
                reads.append((observer.time_series_real_samples if real else observer.time_series_integer_samples, slave, ref))
        size = {"once": steps, "chunks": chunk, "single": 1, "observed": chunk}[stage]
        wall, cpu = time.perf_counter(), time.process_time()
        done = 0
        while done < steps:
            count = min(size, steps - done)
            execution.step(step_count=count)
            for fetch, slave, ref in reads:
                fetch(slave_index=slave, value_reference=ref, from_step=done, sample_count=count)
            done += count
        figures = (time.perf_counter() - wall, time.process_time() - cpu)
        best[stage] = min(best.get(stage, figures), figures)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per mode; the best is reported (default 3)")
    parser.add_argument("--fmu-dir", default=str(ROOT / "fmus"))
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="pendubot_bench_") as tmp:
        tmp = Path(tmp)
        scenario = derived(tmp, "bench_nlc", f"duration = {args.duration}\n")
        build(args.fmu_dir, types=sorted({n.fmu for n in scenario.nodes.values()}))
        best = {}
        for mode in ("inprocess", "fmu"):
            results = [run(scenario, mode, tmp / mode, args.fmu_dir, plot=False, progress=False) for _ in range(args.repeat)]
            if not all(r.ok for r in results):
                print(f"{mode}: run failed: {[r.message for r in results if not r.ok][0]}")
                return 1
            best[mode] = min(results, key=lambda r: r.loop_time)
    ticks = scenario.n_ticks
    n_fmus = len(scenario.nodes)
    print(f"NLC cascade, {args.duration:g} s simulated = {ticks} ticks of 5 ms, {n_fmus} nodes, best of {args.repeat}")
    print(f"{'mode':<10} {'loop s':>8} {'RTF loop':>9} {'whole s':>8} {'RTF whole':>10} {'us/tick':>8}")
    for mode, r in best.items():
        print(
            f"{mode:<10} {r.loop_time:8.3f} {ticks * BASE_STEP / r.loop_time:9.1f} {r.wall_time:8.3f} "
            f"{r.real_time_factor:10.1f} {r.loop_time / ticks * 1e6:8.1f}"
        )
    fmu, inproc = best["fmu"], best["inprocess"]
    ratio = fmu.loop_time / inproc.loop_time
    cost = (fmu.loop_time - inproc.loop_time) / (ticks * n_fmus) * 1e6
    rtf = ticks * BASE_STEP / fmu.loop_time
    print(f"FMU / in-process wall-time ratio (loop): {ratio:.2f}   (target <= 2)")
    print(f"FMI cost per FMU per tick: {cost:.2f} us   (target <= 5)")
    print(f"real-time factor, FMU mode (loop): {rtf:.1f}   (target >= 100)")

    with tempfile.TemporaryDirectory(prefix="pendubot_bench_") as tmp:
        tmp = Path(tmp)
        exportable = derived(tmp, "bench_ssp", f"duration = {args.duration}\ndisturbances = []\n")
        jacobi = min(
            (run(exportable, "fmu", tmp / "j", args.fmu_dir, plot=False, progress=False, ordering="jacobi") for _ in range(args.repeat)),
            key=lambda r: r.loop_time,
        )
        lib = min((run_libcosim(exportable, tmp / "l", args.fmu_dir, plot=False) for _ in range(args.repeat)), key=lambda r: r.loop_time)
    print(
        f"fmpy master (jacobi, FMUs): {jacobi.loop_time:.3f} s (CPU {jacobi.loop_cpu:.3f} s)   "
        f"libcosim (same FMUs, SSP): {lib.loop_time:.3f} s (CPU {lib.loop_cpu:.3f} s)"
    )
    print(
        f"libcosim / fmpy-master wall-time ratio: {lib.loop_time / jacobi.loop_time:.2f} "
        f"(CPU time {lib.loop_cpu / jacobi.loop_cpu:.2f})   (target >= 1.5)"
    )

    with tempfile.TemporaryDirectory(prefix="pendubot_bench_") as tmp:
        tmp = Path(tmp)
        c_dir = tmp / "cfmus"
        cbuild.build(c_dir, types=sorted({n.fmu for n in scenario.nodes.values()}), windows=False, versions=("2.0",))
        c_scenario = derived(tmp, "bench_nlc_c", f"duration = {args.duration}\n")
        c_fmu = min(
            (run(c_scenario, "fmu", tmp / "c", c_dir, plot=False, progress=False) for _ in range(args.repeat)), key=lambda r: r.loop_time
        )
        exportable = derived(tmp, "bench_ssp_c", f"duration = {args.duration}\ndisturbances = []\n")
        lib_c = min(
            (run_libcosim(exportable, tmp / "lc", c_dir, plot=False, fmu_kind="c", chunk=CHUNK) for _ in range(args.repeat)),
            key=lambda r: r.loop_time,
        )
        stages = libcosim_stages(export_ssp(exportable, tmp / "c.ssp", c_dir, "c"), exportable, CHUNK, args.repeat)
    print(
        f"C FMUs, fmpy master: {c_fmu.loop_time:.3f} s   in-process Python: {inproc.loop_time:.3f} s   "
        f"ratio {c_fmu.loop_time / inproc.loop_time:.2f} (CPU time {c_fmu.loop_cpu / inproc.loop_cpu:.2f})   (target <= 1.0)"
    )
    print(
        f"libcosim, C FMUs: {lib_c.loop_time:.3f} s (CPU {lib_c.loop_cpu:.3f} s)   fmpy master, pythonfmu FMUs: {fmu.loop_time:.3f} s "
        f"(CPU {fmu.loop_cpu:.3f} s; jacobi {jacobi.loop_time:.3f} s)"
    )
    print(
        f"libcosim with C FMUs / fmpy master with pythonfmu FMUs: {lib_c.loop_time / fmu.loop_time:.2f} "
        f"(CPU time {lib_c.loop_cpu / fmu.loop_cpu:.2f}; jacobi {lib_c.loop_time / jacobi.loop_time:.2f})   (target <= 0.33)"
    )
    print(f"libcosim, C FMUs / libcosim, pythonfmu FMUs: {lib_c.loop_time / lib.loop_time:.2f}")
    steps = ticks + 1
    print(f"libcosim with the {n_fmus} C FMUs, per macro step (best of {args.repeat}; the wall / CPU gap is waiting for a CPU):")
    print(f"{'stage':<58} {'wall us':>8} {'CPU us':>8} {'CPU us/FMU':>11}")
    lines = [
        ("libcosim stepping alone, one step() call", stages["once"]),
        (f"libcosim stepping alone, step() calls of {CHUNK} steps", stages["chunks"]),
        ("libcosim stepping alone, one step() call per step", stages["single"]),
        (f"+ observer of the {len(exportable.record)} recorded variables, read per chunk", stages["observed"]),
        ("+ rows, CSV, limit check: run_libcosim's whole loop", (lib_c.loop_time, lib_c.loop_cpu)),
        ("(fmpy master, the same C FMUs, gauss-seidel)", (c_fmu.loop_time, c_fmu.loop_cpu)),
        ("(fmpy master, pythonfmu FMUs, gauss-seidel)", (fmu.loop_time, fmu.loop_cpu)),
    ]
    for name, (wall, cpu) in lines:
        print(f"{name:<58} {wall / steps * 1e6:8.1f} {cpu / steps * 1e6:8.1f} {cpu / steps / n_fmus * 1e6:11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
