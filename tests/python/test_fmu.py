"""HeadModel.fmu against fmpy: validation, simulation with force and blast inputs compared
with the library run of the same case (examples/cosim_reference.rs), FMU-state resume
(also deserialised into a fresh instance), and a clean fmi_call_logger trace.

The FMU and the reference example are built here (tools/build_fmu.sh: one `cargo build
--release` of the FMU's packages and the example, then the packager), so the test works on a
clean clone.
The 12 mm head keeps it fast."""

import csv
import io
import math
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
FMU = ROOT / "target" / "fmu" / "HeadModel.fmu"
REF = ROOT / "target" / "release" / "examples" / "cosim_reference"
H_ELEM = 0.012
COMM = 1e-4
STOP = 2e-3


@pytest.fixture(scope="session")
def fmu():
    # The FMU and the reference example in one cargo build, as tools/test.sh builds them (two
    # separate builds resolve features differently and compile headmodel twice).
    subprocess.run(["bash", str(ROOT / "tools" / "build_fmu.sh"), "-q"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    return str(FMU)


def signal(kind):
    t = np.arange(int(round(STOP / COMM)) + 1) * COMM
    fy = np.zeros_like(t)
    p = np.zeros_like(t)
    if kind == "force":
        fy = -4000.0 * np.sin(math.pi * np.clip(t / 1.5e-3, 0.0, 1.0))
    else:
        tau = t / 1.0e-3
        p = np.where(tau <= 1.0, 1.5e5 * (1.0 - tau) * np.exp(-2.0 * tau), 0.0)
    sig = np.zeros(len(t), dtype=[("time", np.float64), ("impact.force.x", np.float64),
                                  ("impact.force.y", np.float64), ("impact.force.z", np.float64),
                                  ("blast.overpressure", np.float64)])
    sig["time"] = t
    sig["impact.force.y"] = fy
    sig["blast.overpressure"] = p
    return sig


def reference(sig, tmp_path):
    path = tmp_path / "input.csv"
    with open(path, "w") as f:
        f.write("t_s,fx_N,fy_N,fz_N,p_Pa\n")
        for r in sig:
            f.write(",".join(repr(float(x)) for x in r) + "\n")
    out = subprocess.run([str(REF), str(path), repr(H_ELEM), repr(COMM), repr(STOP)], check=True,
                         capture_output=True, text=True).stdout
    rows = list(csv.reader(io.StringIO(out)))
    names = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: data[:, i] for i, n in enumerate(names)}


OUTPUTS = ["head.acceleration.y", "head.velocity.y", "head.position.y", "impact.position.y",
           "impact.velocity.y", "brain.maxPressure", "brain.minPressure", "solver.timeStep",
           "solver.energyError", "solver.steps", "solver.time", "injury.pressureInjuredVolume",
           "injury.strainInjuredVolume", "injury.vonMisesInjuredVolume", "injury.peakMPS",
           "injury.csdm15", "sensor.frontal.pressure", "sensor.parietal.pressure",
           "sensor.occipital.pressure", "sensor.posteriorFossa.pressure"]


def simulate(fmu, sig, calls=None):
    return simulate_fmu(fmu, start_time=0.0, stop_time=STOP, output_interval=COMM, input=sig,
                        output=OUTPUTS, start_values={"mesh.elementSize": H_ELEM},
                        fmi_call_logger=(calls.append if calls is not None else None))


def test_validate_fmu_has_no_problems(fmu):
    problems = validate_fmu(fmu)
    print("validate_fmu:", problems)
    assert problems == []
    md = read_model_description(fmu)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    names = [v.name for v in md.modelVariables]
    assert "blast.overpressure" in names and "brain.maxPressure" in names
    # The fixed integer parameters of the meshing route and the element order, as fmpy reads them.
    by_name = {v.name: v for v in md.modelVariables}
    for name, start in [("mesh.method", "1"), ("mesh.order", "1")]:
        v = by_name[name]
        assert (v.type, v.causality, v.variability) == ("Integer", "parameter", "fixed"), name
        assert (v.start, v.min, v.max) == (start, "1", "2"), (name, v.start, v.min, v.max)
    # The packaged XML is the committed one (which the Rust tests check against the table).
    with zipfile.ZipFile(fmu) as z:
        packaged = z.read("modelDescription.xml").decode()
        assert set(z.namelist()) >= {"binaries/linux64/HeadModel.so", "documentation/index.html",
                                     "resources/default_head.nii.gz", "resources/materials.json",
                                     "resources/structures.json",
                                     "resources/default_head_compartments.nii.gz"}
        html = z.read("documentation/index.html").decode()
    assert packaged == (ROOT / "modeldescription" / "modelDescription.xml").read_text()
    assert all(f"<code>{n}</code>" in html for n in names)


@pytest.mark.parametrize("kind", ["force", "blast"])
def test_simulation_matches_the_library_run(fmu, kind, tmp_path):
    sig = signal(kind)
    calls = []
    res = simulate(fmu, sig, calls)
    ref = reference(sig, tmp_path)
    assert len(res) == len(ref["time"])
    np.testing.assert_allclose(res["time"], ref["time"], rtol=0, atol=1e-15)
    for name in OUTPUTS:
        np.testing.assert_allclose(res[name], ref[name], rtol=1e-12, atol=1e-300, err_msg=name)
    # Physics sanity: the force pushes the head back, the blast compresses the brain.
    if kind == "force":
        assert res["head.velocity.y"][-1] < 0 and res["impact.velocity.y"].min() < -0.1
        assert res["injury.peakMPS"][-1] > 0 and np.all(np.diff(res["injury.peakMPS"]) >= 0)
    else:
        assert res["brain.maxPressure"].max() > 1e4
    assert res["solver.steps"][-1] == round(STOP / 1e-6)
    assert res["solver.energyError"].max() < 1e-3
    # The call trace: every fmi2 call returned fmi2OK.
    assert any("fmi2DoStep" in c for c in calls)
    kinds = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"}
    statused = [c for c in calls if "->" in c and c.rsplit("->", 1)[1].strip() in kinds]
    assert len(statused) > 3 * len(sig)
    bad = [c for c in statused if c.rsplit("->", 1)[1].strip() != "OK"]
    assert bad == [], bad[:5]


def test_fmu_state_resumes_bit_identically_also_in_a_fresh_instance(fmu, tmp_path):
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(fmu, unzipdir=str(tmp_path / "unpacked with space"))
    sig = signal("force")

    def slave(name):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        return s

    def run(s, k0, k1):
        out = []
        for k in range(k0, k1):
            s.setReal([vr["impact.force.y"]], [float(sig["impact.force.y"][k])])
            s.doStep(currentCommunicationPoint=k * COMM, communicationStepSize=COMM)
            out.append(s.getReal([vr["head.velocity.y"], vr["brain.maxPressure"],
                                  vr["impact.position.y"]]))
        return out

    a = slave("a")
    a.setReal([vr["mesh.elementSize"]], [H_ELEM])
    a.setupExperiment(startTime=0.0, stopTime=STOP)
    a.enterInitializationMode()
    a.exitInitializationMode()
    run(a, 0, 8)
    state = a.getFMUstate()
    blob = a.serializeFMUstate(state)
    first = run(a, 8, 16)
    a.setFMUstate(state)
    again = run(a, 8, 16)
    assert again == first
    with pytest.raises(Exception):
        a.deSerializeFMUstate(blob[:-10])  # truncated: fmi2Error, the instance is in Error
    a.setFMUstate(state)  # a restore leaves the Error state
    assert run(a, 8, 9) == first[:1]
    a.freeFMUstate(state)
    a.terminate()
    a.freeInstance()
    # A fresh instance (never initialised) from the serialized bytes.
    b = slave("b")
    st = b.deSerializeFMUstate(blob)
    b.setFMUstate(st)
    b.freeFMUstate(st)
    assert run(b, 8, 16) == first
    b.terminate()
    b.freeInstance()
