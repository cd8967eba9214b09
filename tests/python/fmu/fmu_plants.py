"""Shared by the FMU import tests: the plant keys that put our exported FMU or the three-tank test plant
(tests/fmu/three_tanks.c) behind tank-plant, and a scenario file around them."""

from __future__ import annotations

from pathlib import Path

THREE_TANKS_KEYS = {
    "model.kind": "fmu",
    "model.fmu_qc": "pump.q_set",
    "model.fmu_qd1": "drain.upper",
    "model.fmu_qd2": "drain.middle",
    "model.fmu_h1": "level.upper",
    "model.fmu_h2": "level.middle",
    "model.fmu_qp": "pump.q",
    "model.fmu_h1_init": "upper.h0",
    "model.fmu_h2_init": "middle.h0",
    "model.fmu_qp_init": "pump.q0",
}
# The three-tank plant at rest with the middle tank at 9 cm (tests/fmu/three_tanks.c).
THREE_TANKS_REST = {"h1": 13.5, "h2": 9.0, "qp": 94.97}


def three_tanks_keys(build_dir: Path) -> dict[str, str]:
    return {**THREE_TANKS_KEYS, "model.fmu": str(build_dir / "tests" / "fmu" / "three_tanks.fmu")}


def our_fmu_keys(build_dir: Path, name: str = "coupled_tanks.fmu") -> dict[str, str]:
    """The exported FMU needs only its path: the model.fmu_* defaults are its variable names."""
    return {"model.kind": "fmu", "model.fmu": str(build_dir / "fmu" / name)}


def set_args(keys: dict[str, str]) -> list[str]:
    return [a for k, v in keys.items() for a in ("--set", f"{k}={v}")]


def write_step_scenario(
    path: Path, name: str, plant_keys: dict[str, str], h1: float, h2: float, qp: float, duration_s: float
) -> Path:
    """A PID step of the H2 setpoint 9 -> 10 cm at t = 10 s, ideal sensors, lockstep (as scenarios/paper_step)."""
    keys = {**plant_keys, "level1.noise_std": "0.0", "level2.noise_std": "0.0", "level1.quant": "0.0"}
    keys["level2.quant"] = "0.0"
    table = ", ".join(f'"{k}" = "{v}"' for k, v in keys.items())
    path.write_text(
        f'name = "{name}"\ndescription = "PID step 9 -> 10 cm on an FMU plant (tests/python/fmu)"\n'
        f'duration_s = {duration_s}\n\n[time]\nmode = "lockstep"\nperiod_s = 0.01\n\n'
        f'[plant]\nmodel = "nonlinear"\nh1_init_cm = {h1}\nh2_init_cm = {h2}\nqp_init_cm3s = {qp}\nseed = 1\n'
        f"set = {{ {table} }}\n\n"
        '[controller]\nalgorithm = "pid"\nsetpoint_cm = 9.0\n\n'
        '[[timeline]]\nt = 10.0\nsetpoint_cm = 10.0\nnote = "setpoint step"\n'
    )
    return path
