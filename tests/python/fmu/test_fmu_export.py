"""The exported FMUs (build/fmu, fmu/CMakeLists.txt): `fmpy validate` is clean, the archive holds what FMI asks
for (binary per platform, sources, buildDescription.xml), the sources compile on their own, and `fmpy simulate`
on an input profile gives the levels of `tank-plant simulate` on the same profile (docs/fmi.md)."""

from __future__ import annotations

import csv
import ctypes
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

FMI2 = ("coupled_tanks.fmu", "binaries/linux64/coupled_tanks.so")
FMI3 = ("coupled_tanks_fmi3.fmu", "binaries/x86_64-linux/coupled_tanks.so")

# Command rows (t, q_cmd): steps up and down, one between two samples (12.345 s), one beyond the pump limit
# (clamped to 300), the pump off; the drain qd2 = -20 cm^3/s opens at 20 s and closes at 45 s.
COMMANDS = [(0.0, 95.64), (5.0, 130.0), (12.345, 60.0), (20.0, 400.0), (26.5, 0.0), (34.0, 95.64), (60.0, 95.64)]
DRAIN = [(0.0, 0.0), (20.0, -20.0), (45.0, 0.0)]
START = {"H1_start": 13.6, "H2_start": 9.0, "Qp_start": 95.64}


def fmpy_cli() -> Path:
    return Path(sys.executable).parent / "fmpy"


@pytest.fixture(params=[FMI2, FMI3], ids=["fmi2", "fmi3"])
def fmu(request: pytest.FixtureRequest, build_dir: Path) -> tuple[Path, str]:
    name, binary = request.param
    path = build_dir / "fmu" / name
    assert path.exists(), f"{path} is missing: the normal build makes it (cmake --build build)"
    return path, binary


def test_fmpy_validate_is_clean(fmu: tuple[Path, str]) -> None:
    out = subprocess.run([fmpy_cli(), "validate", fmu[0]], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "No problems found" in out.stdout


def test_archive_layout(fmu: tuple[Path, str]) -> None:
    path, binary = fmu
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        description = z.read("modelDescription.xml").decode()
        assert binary in names
        sources = {n.removeprefix("sources/") for n in names if n.startswith("sources/") and n.endswith(".c")}
        assert {"fmu_slave.c", "fmu_vars.c", "tank_model.c", "tank_nonlinear.c", "tank_error.c"} <= sources
        if "fmi3" in path.name:
            build = z.read("sources/buildDescription.xml").decode()
            listed = set(re.findall(r'<SourceFile name="([^"]+)"', build))
            assert "fmi3_functions.c" in listed
        else:
            listed = set(re.findall(r'<File name="([^"]+)"', description))
            assert "fmi2_functions.c" in listed
        assert listed == sources


def test_sources_compile_alone(fmu: tuple[Path, str], tmp_path: Path, build_dir: Path) -> None:
    """What a bench that compiles sources does: the FMU's sources, the FMI headers and SUNDIALS, nothing else."""
    path, _ = fmu
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    headers = next(Path(sys.executable).parent.parent.glob("lib/python3*/site-packages/fmpy/c-code"))
    so = tmp_path / "from_sources.so"
    libs = ["sundials_cvode", "sundials_nvecserial", "sundials_sunmatrixdense", "sundials_sunlinsoldense"]
    libs += ["sundials_sunnonlinsolfixedpoint", "m"]
    cmd = ["cc", "-std=c11", "-D_DEFAULT_SOURCE", "-O1", "-fPIC", "-shared", "-I", str(headers), "-o", str(so)]
    cmd += [str(p) for p in sorted((tmp_path / "sources").glob("*.c"))] + [f"-l{lib}" for lib in libs]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(so))
    version = "fmi3GetVersion" if "fmi3" in path.name else "fmi2GetVersion"
    getattr(lib, version).restype = ctypes.c_char_p
    assert getattr(lib, version)().decode() in {"2.0", "3.0"}


def value_at(table: list[tuple[float, float]], t: float, after: bool) -> float:
    v = table[0][1]
    for ti, x in table:
        if ti < t or (after and ti <= t):
            v = x
    return v


def write_profile(tmp: Path) -> tuple[Path, Path, Path]:
    """The same profile three ways: tank-plant's command file and events file, fmpy's input file (a step is
    two rows at the same time, before and after)."""
    cmds = tmp / "cmds.csv"
    cmds.write_text("t,q_cmd\n" + "".join(f"{t},{q}\n" for t, q in COMMANDS))
    events = tmp / "drain.events"
    events.write_text("".join(f"{t} disturbance.qd2 {q}\n" for t, q in DRAIN[1:]))
    rows = ["time,q_cmd,qd1,qd2"]
    for t in sorted({t for t, _ in COMMANDS} | {t for t, _ in DRAIN}):
        before = (value_at(COMMANDS, t, False), value_at(DRAIN, t, False))
        after = (value_at(COMMANDS, t, True), value_at(DRAIN, t, True))
        if t > 0 and before != after:
            rows.append(f"{t},{before[0]},0,{before[1]}")
        rows.append(f"{t},{after[0]},0,{after[1]}")
    inputs = tmp / "inputs.csv"
    inputs.write_text("\n".join(rows) + "\n")
    return cmds, events, inputs


def max_level_difference(plant_csv: Path, fmu_csv: Path) -> float:
    with plant_csv.open() as f:
        plant = {round(float(r["t"]), 6): (float(r["h1"]), float(r["h2"])) for r in csv.DictReader(f)}
    with fmu_csv.open() as f:
        fmu = {round(float(r["time"]), 6): (float(r["H1"]), float(r["H2"])) for r in csv.DictReader(f)}
    assert set(plant) <= set(fmu) and len(plant) == 6001
    return max(max(abs(a - b) for a, b in zip(plant[t], fmu[t], strict=True)) for t in plant)


def simulate_both(fmu: Path, tmp: Path, build_dir: Path, rtol: float, atol: float) -> float:
    cmds, events, inputs = write_profile(tmp)
    plant_csv = tmp / "plant.csv"
    subprocess.run(
        [build_dir / "bin" / "tank-plant", "simulate", "--input", cmds, "--output", plant_csv, "--events", events,
         "--h1", "13.6", "--h2", "9", "--set", "model.qp_init=95.64", "--set", f"model.rtol={rtol}",
         "--set", f"model.atol={atol}"],
        check=True,
    )  # fmt: skip
    fmu_csv = tmp / "fmu.csv"
    starts = [str(x) for kv in {**START, "rtol": rtol, "atol": atol}.items() for x in kv]
    subprocess.run(
        [fmpy_cli(), "simulate", fmu, "--input-file", inputs, "--output-file", fmu_csv, "--output-interval", "0.01",
         "--stop-time", "60", "--start-values", *starts],
        check=True, capture_output=True,
    )  # fmt: skip
    return max_level_difference(plant_csv, fmu_csv)


def test_fmpy_simulate_matches_tank_plant_simulate(fmu: tuple[Path, str], tmp_path: Path, build_dir: Path) -> None:
    """Within 1e-6 cm at rtol 1e-10 (both sides). tank-plant simulate steps freely and interpolates the samples,
    the FMU stops at every 10 ms communication point: at the default rtol 1e-8 the two integrations differ by
    8.6e-6 cm (each within the model's accuracy, docs/plant_model.md), at 1e-10 by 2.5e-7 cm."""
    diff = simulate_both(fmu[0], tmp_path, build_dir, 1e-10, 1e-12)
    print(f"{fmu[0].name}: max |dH| = {diff:.3g} cm at rtol 1e-10")
    assert diff < 1e-6


def test_default_tolerances_within_the_model_accuracy(tmp_path: Path, build_dir: Path) -> None:
    diff = simulate_both(build_dir / "fmu" / FMI2[0], tmp_path, build_dir, 1e-8, 1e-10)
    print(f"max |dH| = {diff:.3g} cm at the default rtol 1e-8")
    assert diff < 2e-5
