"""A params file carried into the FMU by the files `tendon-joint truth` / `calibrate` write beside it:
the start-values JSON (fmpy's `start_values`) and the SSP parameter set (.ssv), read back by fmpy's
SSP reader, which validates it against the SSP 1.0 schema. The evidence that they carry the params:
the FMU, simulated by fmpy with them, comes to rest at the library's static equilibrium for the same
params file (`tendon-joint --params FILE fk`), and far from the nominal one."""

from __future__ import annotations

import json
import subprocess
import tomllib

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.ssp.ssd import read_ssv

from conftest import VERSIONS, fmu_path
from zenoh_util import RIG_BIN

H = [0.001, -0.0005, 0.0, 0.0002]


def cli(*args: str) -> dict:
    r = subprocess.run([str(RIG_BIN), *args, "--json"], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    """A hidden truth without friction (so that the joint comes to rest at the static
    equilibrium), with the files beside it."""
    d = tmp_path_factory.mktemp("params")
    files = {"toml": d / "truth.toml", "json": d / "start.json", "ssv": d / "truth.ssv"}
    out = cli("truth", "--seed", "3", "--friction", "0", "0", "--out", str(files["toml"]),
              "--start-values", str(files["json"]), "--ssv", str(files["ssv"]))
    assert sorted(out["also_written"]) == sorted([str(files["json"]), str(files["ssv"])])
    return files


def at_rest(version: str, start_values: dict) -> np.ndarray:
    """theta after 2 s of the FMU holding H from rest at theta = 0 (fmpy's simulate_fmu)."""
    res = simulate_fmu(str(fmu_path(version)), stop_time=2.0, output_interval=0.01,
                       start_values={**start_values, **{f"h{k + 1}": h for k, h in enumerate(H)}},
                       output=["theta1", "theta2", "theta3"])
    return np.array([res["theta1"][-1], res["theta2"][-1], res["theta3"][-1]])


def test_the_start_values_are_the_params_file(truth):
    p = tomllib.loads(truth["toml"].read_text())
    sv = json.loads(truth["json"].read_text())
    assert sv["EA"] == p["ea"] and sv["L_route"] == p["l_route"] and sv["gyroscopic"] is p["gyroscopic"]
    for k in range(4):
        assert sv[f"h0_{k + 1}"] == p["actuator_offsets"][k]
        for a, axis in enumerate("xyz"):
            assert sv[f"O{k + 1}_{axis}"] == p["layout"]["origins"][k][a]
            assert sv[f"I{k + 1}_{axis}"] == p["layout"]["insertions"][k][a]
    for a, axis in enumerate("xyz"):
        assert sv[f"B_{axis}"] == p["damping"][a]
    assert sv["mu_s"] == p["friction"]["mu_static"] == 0.0
    # the experiment's settings are not the rig's: not written
    assert not {"rtol", "atol", "max_steps", "theta1_0", "zenoh_mode"} & set(sv)
    # every name is a parameter of both FMUs
    from fmpy import read_model_description
    for version in VERSIONS:
        params = {v.name for v in read_model_description(str(fmu_path(version))).modelVariables
                  if v.causality == "parameter"}
        assert set(sv) <= params, set(sv) - params


def test_the_ssv_is_valid_ssp_and_holds_the_same_values(truth):
    ps = read_ssv(str(truth["ssv"]))  # validates against SystemStructureParameterValues.xsd
    sv = json.loads(truth["json"].read_text())
    got = {}
    for p in ps.parameters:
        got[p.name] = (p.value == "true") if p.type == "Boolean" else float(p.value)
        if p.type == "Real":
            assert p.unit, p.name
    assert got == sv


@pytest.mark.parametrize("version", VERSIONS)
def test_the_fmu_with_the_start_values_rests_where_the_library_says(truth, version):
    expected = np.array(cli("--params", str(truth["toml"]), "fk", "--h", *map(str, H))["theta"])
    nominal = np.array(cli("fk", "--h", *map(str, H))["theta"])
    sv = json.loads(truth["json"].read_text())
    from_ssv = {p.name: (p.value == "true") if p.type == "Boolean" else float(p.value)
                for p in read_ssv(str(truth["ssv"])).parameters}
    for start in (sv, from_ssv):
        theta = at_rest(version, start)
        assert np.all(np.isfinite(theta))
        assert np.max(np.abs(theta - expected)) < 1e-6, (theta, expected)
    # the params matter here: without them the FMU rests at the nominal equilibrium, far away
    assert np.max(np.abs(expected - nominal)) > 5e-3
    assert np.max(np.abs(at_rest(version, {}) - nominal)) < 1e-6
