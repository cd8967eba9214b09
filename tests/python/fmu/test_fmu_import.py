"""model.kind = fmu without a bus (docs/fmi.md): `tank-plant simulate` on our exported FMU equals the builtin
model, the three-tank FMI 3.0 test plant runs (also under the PID in SIL), and every FMU problem is a clear
message at start-up or a clean stop with the FMU's own words at run time."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from .fmu_plants import THREE_TANKS_REST, our_fmu_keys, set_args, three_tanks_keys, write_step_scenario

REPO = Path(__file__).resolve().parents[3]
COMMANDS = "t,q_cmd\n0,95.64\n5,130\n12.345,60\n20,400\n26.5,0\n34,95.64\n60,95.64\n"
START = ["--h1", "13.6", "--h2", "9", "--set", "model.qp_init=95.64"]


def simulate(build_dir: Path, tmp: Path, args: list[str], commands: str = COMMANDS) -> subprocess.CompletedProcess[str]:
    (tmp / "cmds.csv").write_text(commands)
    (tmp / "drain.events").write_text("20 disturbance.qd2 -20\n45 disturbance.qd2 0\n")
    cmd = [str(build_dir / "bin" / "tank-plant"), "simulate", "--input", str(tmp / "cmds.csv"), "--output"]
    cmd += [str(tmp / "states.csv"), *args]
    # A private TMPDIR: the tests see that the unpacked FMU is removed again.
    (tmp / "tmp").mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp / "tmp")}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False, env=env)


def levels(path: Path) -> list[tuple[float, float, float]]:
    with path.open() as f:
        return [(float(r["t"]), float(r["h1"]), float(r["h2"])) for r in csv.DictReader(f)]


@pytest.mark.parametrize("name", ["coupled_tanks.fmu", "coupled_tanks_fmi3.fmu"])
def test_round_trip_equals_the_builtin_model(name: str, build_dir: Path, tmp_path: Path) -> None:
    """Our FMU behind tank-plant simulate = the builtin model within 1e-6 cm (measured 7.7e-8 cm: the builtin path
    interpolates between free CVODE steps, the FMU stops at every sample)."""
    events = ["--events", str(tmp_path / "drain.events")]
    r = simulate(build_dir, tmp_path, [*START, *events])
    assert r.returncode == 0, r.stderr
    builtin = levels(tmp_path / "states.csv")
    r = simulate(build_dir, tmp_path, [*START, *events, *set_args(our_fmu_keys(build_dir, name))])
    assert r.returncode == 0, r.stderr
    fmu = levels(tmp_path / "states.csv")
    assert len(fmu) == len(builtin) == 6001
    diff = max(max(abs(a[1] - b[1]), abs(a[2] - b[2])) for a, b in zip(builtin, fmu, strict=True))
    print(f"{name}: max |dH| = {diff:.3g} cm")
    assert diff < 1e-6


def test_three_tanks_rests_and_responds(build_dir: Path, tmp_path: Path) -> None:
    rest = ["--h1", "13.5", "--h2", "9", "--set", "model.qp_init=94.97"]
    r = simulate(
        build_dir, tmp_path, [*rest, *set_args(three_tanks_keys(build_dir))], "t,q_cmd\n0,94.97\n10,110\n60,110\n"
    )
    assert r.returncode == 0, r.stderr
    rows = levels(tmp_path / "states.csv")
    before = [h2 for t, _, h2 in rows if t <= 10.0]
    assert max(abs(h2 - 9.0) for h2 in before) < 2e-3
    assert rows[-1][2] > 10.0  # the middle tank rises with the pump


def test_three_tanks_pid_in_sil(build_dir: Path, tmp_path: Path) -> None:
    """The PID on the three-tank plant, in one process (tank-sil): the same plant path as the bus run."""
    rest = THREE_TANKS_REST
    scenario = write_step_scenario(
        tmp_path / "three.toml",
        "fmu_three_tanks_sil",
        three_tanks_keys(build_dir),
        rest["h1"],
        rest["h2"],
        rest["qp"],
        60.0,
    )
    out = tmp_path / "run"
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "run", str(scenario), "--sil", "--out", str(out), "--no-progress",
         "--build-dir", str(build_dir)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["states"]["final_state"] == "RUN" and m["states"]["first_safe_t"] is None
    step = m["steps"][0]
    assert step["settled"] and abs(step["steady_state_error"]) < 0.01


def fake_fmu(path: Path, description: str, files: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", description)
        for name, data in (files or {}).items():
            z.writestr(name, data)
    return path


def description(version: str, interface: str, extra: str = "") -> str:
    token = "guid" if version == "2.0" else "instantiationToken"
    return (
        f'<?xml version="1.0"?>\n<fmiModelDescription fmiVersion="{version}" modelName="fake" {token}="{{x}}">\n'
        f'  <{interface} modelIdentifier="fake" {extra}/>\n  <ModelVariables/>\n</fmiModelDescription>\n'
    )


def three_tanks(build_dir: Path, **changes: str) -> list[str]:
    return set_args({**three_tanks_keys(build_dir), **changes})


def fake(
    t: Path, name: str, version: str, interface: str, extra: str = "", files: dict[str, bytes] | None = None
) -> list[str]:
    path = fake_fmu(t / name, description(version, interface, extra), files)
    return set_args({"model.kind": "fmu", "model.fmu": str(path)})


CASES = {
    "missing variable": (lambda b, t: three_tanks(b, **{"model.fmu_h2": "level.bottom"}), 2,
                         "model.fmu_h2 = 'level.bottom': no such variable in"),
    "wrong causality": (lambda b, t: three_tanks(b, **{"model.fmu_qc": "pump.q"}), 2,
                        "model.fmu_qc = 'pump.q': causality output; allowed: input"),
    "no file": (lambda b, t: set_args({"model.kind": "fmu", "model.fmu": str(t / "none.fmu")}), 2, "cannot open"),
    "model.fmu unset": (lambda b, t: set_args({"model.kind": "fmu"}), 2,
                        "[model] fmu = '': required when model.kind = fmu"),
    "level output unset": (lambda b, t: three_tanks(b, **{"model.fmu_h1": ""}), 2,
                           "[model] fmu_h1 = '': required when model.kind = fmu"),
    "not a zip": (lambda b, t: set_args(our_fmu_keys(b) | {"model.fmu": str(_write(t / "x.fmu", b"hello"))}), 2,
                  "not a ZIP archive"),
    "model exchange only": (lambda b, t: fake(t, "me.fmu", "2.0", "ModelExchange"), 2,
                            "has no co-simulation interface (it offers model exchange)"),
    "FMI 1.0": (lambda b, t: fake(t, "v1.fmu", "1.0", "CoSimulation"), 2, "fmiVersion = '1.0': allowed 2.0 or 3.x"),
    "needs its tool": (lambda b, t: fake(t, "tool.fmu", "2.0", "CoSimulation", 'needsExecutionTool="true"'), 2,
                       "needs its execution tool"),
    "unsafe entry": (lambda b, t: fake(t, "slip.fmu", "2.0", "CoSimulation", "", {"../evil.txt": b"x"}), 2,
                     "entry '../evil.txt': a name that leaves the archive's directory"),
    "fixed internal step": (lambda b, t: [*three_tanks(b), "--set", "time.period=0.0015"], 2,
                            "fixedInternalStepSize = 0.001 s does not divide the plant period 0.0015 s"),
    "unconnected disturbance": (
        lambda b, t: [*three_tanks(b, **{"model.fmu_qd2": ""}), "--set", "disturbance.qd2=-5"], 2,
        "[disturbance] qd2 = '-5': the FMU has no input for it"),
    "failing step": (lambda b, t: [*three_tanks(b), "--set", "model.fmu_start=fail.at=5"], 1,
                     "step at t = 4.990000 s doStep failed (Error); the FMU said: [logStatusError] fmi3DoStep"),
}  # fmt: skip


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("case", sorted(CASES))
def test_fmu_problems_are_clear(case: str, build_dir: Path, tmp_path: Path) -> None:
    make_args, status, message = CASES[case]
    r = simulate(build_dir, tmp_path, make_args(build_dir, tmp_path), "t,q_cmd\n0,94.97\n10,100\n")
    assert r.returncode == status, r.stderr
    assert message in r.stderr, r.stderr
    assert not list((tmp_path / "tmp").iterdir()), "the unpacked FMU was left behind"


def test_wrong_platform_lists_what_the_fmu_has(build_dir: Path, tmp_path: Path) -> None:
    md = (
        '<?xml version="1.0"?>\n<fmiModelDescription fmiVersion="3.0" modelName="fake" instantiationToken="{x}">\n'
        '  <CoSimulation modelIdentifier="fake"/>\n  <ModelVariables>\n'
        '    <Float64 name="u" valueReference="1" causality="input" start="0"/>\n'
        '    <Float64 name="y1" valueReference="2" causality="output"/>\n'
        '    <Float64 name="y2" valueReference="3" causality="output"/>\n  </ModelVariables>\n</fmiModelDescription>\n'
    )
    fmu = fake_fmu(tmp_path / "win.fmu", md, {"binaries/x86_64-windows/fake.dll": b"MZ", "sources/fake.c": b""})
    keys = {"model.kind": "fmu", "model.fmu": str(fmu), "model.fmu_qc": "u", "model.fmu_h1": "y1", "model.fmu_h2": "y2"}
    keys |= {"model.fmu_qd1": "", "model.fmu_qd2": "", "model.fmu_qp": "", "model.fmu_h1_init": ""}
    keys |= {"model.fmu_h2_init": "", "model.fmu_qp_init": ""}
    r = simulate(build_dir, tmp_path, set_args(keys), "t,q_cmd\n0,1\n1,1\n")
    assert r.returncode == 2
    assert (
        "no binary for this platform (binaries/x86_64-linux/fake.so); the FMU has binaries for: x86_64-windows"
        in r.stderr
    )
    assert "it has sources" in r.stderr


def test_off_grid_command_with_a_fixed_step_fmu(build_dir: Path, tmp_path: Path) -> None:
    r = simulate(build_dir, tmp_path, three_tanks(build_dir), "t,q_cmd\n0,94.97\n10.005,100\n20,100\n")
    assert r.returncode == 2
    assert "cannot vary its communication step size (canHandleVariableCommunicationStepSize = false)" in r.stderr
