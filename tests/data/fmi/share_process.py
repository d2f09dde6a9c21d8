"""Run every wcfmi FMU of a folder in ONE host process, as a notebook would: print JSON results per phase.

Usage: python share_process.py FOLDER. Phases, each on the same inputs:
  sequence  ``fmpy.simulate_fmu`` on each FMU in turn (each extracted to a temporary folder, deleted after);
  reverse   the same in the reverse order;
  alive     every FMU extracted and instantiated at once, stepped in lockstep, then all freed and deleted;
  reload    the first FMU again after all the others were freed.
The result of a run is the last row of its outputs, so equal numbers mean each FMU ran its own model.
"""

import json
import shutil
import sys
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

STOP, STEP = 0.5, 1e-3  # past the synthetic user's first push onset


OFFLINE = {"CanDrive": {"simulated_drive": True, "feedback_timeout": 0.5, "heartbeat_timeout": 1.0}}
"""Start values that let an FMU run here: the CAN drive on its own simulated drive, with deadlines that a
loaded machine's stall does not miss."""


def inputs(md):
    """A distinct nonzero value for each Real input (its name's rank), so every model moves."""
    return {v.name: 0.5 + 0.25 * k for k, v in enumerate(v for v in md.modelVariables
                                                        if v.causality == "input" and v.type == "Real")}


def start_values(md):
    return {**OFFLINE.get(md.modelName, {}), **inputs(md)}


def outputs(md):
    return [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def simulate(fmu):
    md = read_model_description(str(fmu))
    result = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP,
                          start_values=start_values(md), output=[v.name for v in outputs(md)])
    return [float(result[v.name][-1]) for v in outputs(md)]


def alive(fmus):
    """Every FMU instantiated at once and stepped in lockstep; the last outputs of each."""
    live = []
    for fmu in fmus:
        md = read_model_description(str(fmu))
        folder = extract(str(fmu))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=fmu.stem)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        refs = {v.name: v.valueReference for v in md.modelVariables}
        for name, value in start_values(md).items():  # where simulate_fmu sets them
            setter = slave.setBoolean if isinstance(value, bool) else slave.setReal  # as OFFLINE and inputs()
            setter([refs[name]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        live.append((fmu, slave, folder, [v.valueReference for v in outputs(md)]))
    for k in range(round(STOP / STEP)):
        for _, slave, _, _ in live:
            # the communication points and steps simulate_fmu gives (its steps differ from STEP by rounding)
            slave.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=(k + 1) * STEP - k * STEP)
    found = {fmu.stem: [float(x) for x in slave.getReal(vrs)] for fmu, slave, _, vrs in live}
    for _, slave, folder, _ in live:
        slave.terminate()
        slave.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
    return found


def main(folder):
    fmus = sorted(Path(folder).glob("*.fmu"))
    report = {"sequence": {f.stem: simulate(f) for f in fmus},
              "reverse": {f.stem: simulate(f) for f in reversed(fmus)}}
    report["alive"] = alive(fmus)
    report["reload"] = {fmus[0].stem: simulate(fmus[0])}
    report["tempdir"] = tempfile.gettempdir()
    print(json.dumps(report))


if __name__ == "__main__":
    main(sys.argv[1])
