"""wcfmi.ssp on a tiny valid system (a gain and an integrator in a loop): validate, round trip, libcosimpy,
and the semantic refusals of broken variants of it, each naming its file and line."""

import math
import zipfile
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import needs

needs("lxml", "pythonfmu")

from pythonfmu.builder import FmuBuilder  # noqa: E402

from wcfmi.errors import SspError  # noqa: E402
from wcfmi.ssp import (  # noqa: E402
    Annotation,
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    Unit,
    libcosim_problems,
    load,
    ssd_bytes,
    ssv_bytes,
    validate,
    variants,
    write_ssp,
)

DATA = Path(__file__).parent / "data" / "ssp"
GAIN_FMU, INTEGRATOR_FMU = "resources/SspGain.fmu", "resources/SspIntegrator.fmu"


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The two FMUs, built once per session from the slave scripts in tests/data/ssp."""
    folder = tmp_path_factory.mktemp("ssp-fmus")
    base = DATA / "ssp_fmu_base.py"
    gain = FmuBuilder.build_FMU(DATA / "ssp_gain.py", dest=folder, project_files=[base])
    integrator = FmuBuilder.build_FMU(DATA / "ssp_integrator.py", dest=folder, project_files=[base])
    return {GAIN_FMU: gain, INTEGRATOR_FMU: integrator}


def closed_loop() -> System:
    """x' = -k x: the gain's rate drives the integrator, whose angle drives the gain; parameters at component
    level, one set in its own .ssv file and one inline."""
    gain = Component(
        "gain", GAIN_FMU,
        connectors=(Connector("u", "input", unit="rad"), Connector("y", "output", unit="rad/s")),
        parameter_bindings=(ParameterBinding(ParameterSet("fast", (Parameter("k", 2.0, unit="1/s"),),
                                                          units=(Unit.of("1/s"),)), source="resources/gain.ssv"),),
    )
    integrator = Component(
        "integrator", INTEGRATOR_FMU,
        connectors=(Connector("u", "input", unit="rad/s"), Connector("x", "output", unit="rad")),
        parameter_bindings=(ParameterBinding(ParameterSet("start", (Parameter("x0", 0.5, unit="rad"),))),),
    )
    return System(
        "decay", elements=(gain, integrator),
        connections=(Connection("gain", "y", "integrator", "u"), Connection("integrator", "x", "gain", "u")),
        units=(Unit.of("rad"), Unit.of("rad/s")),
        default_experiment=DefaultExperiment(0.0, 1.0, 1e-3, "jacobi"),
    )


def open_loop() -> System:
    """A second variant with system connectors and system-level parameters (one through a prefix)."""
    loop = closed_loop()
    gain, integrator = (replace(c, parameter_bindings=()) for c in loop.elements)
    parameters = ParameterSet("system", (Parameter("gain.k", 3.0, unit="1/s"),))
    prefixed = ParameterSet("integrator", (Parameter("x0", 0.25, unit="rad"),))
    return replace(
        loop, elements=(gain, integrator), variant="Open.ssd", structure_name="decay-open",
        connectors=(Connector("theta", "input", unit="rad"), Connector("angle", "output", unit="rad")),
        connections=(Connection(None, "theta", "gain", "u"), Connection("gain", "y", "integrator", "u"),
                     Connection("integrator", "x", None, "angle")),
        parameter_bindings=(ParameterBinding(parameters), ParameterBinding(prefixed, prefix="integrator.")),
        units=(*loop.units, Unit.of("1/s")),
    )


def write(folder: Path, fmus, *systems: System, drop: tuple[str, ...] = ()) -> Path:
    """Write ``systems`` (the closed loop by default) with the FMUs, except those in ``drop``."""
    resources = {name: path for name, path in fmus.items() if name not in drop}
    return write_ssp(folder, systems or (closed_loop(),), resources=resources)


def line_of(file: Path, text: str, occurrence: int = 1) -> int:
    """The line of ``file`` holding the ``occurrence``-th match of ``text``."""
    lines = [n for n, line in enumerate(file.read_text().splitlines(), start=1) if text in line]
    return lines[occurrence - 1]


def only_problem(problems):
    assert len(problems) == 1, "\n".join(map(str, problems))
    return problems[0]


# --- a valid system ---------------------------------------------------------------------------------------------

def test_valid_folder_and_archive_validate_clean(tmp_path, fmus):
    folder = write(tmp_path / "pkg", fmus, closed_loop(), open_loop())
    archive = write(tmp_path / "pkg.ssp", fmus, closed_loop(), open_loop())
    assert validate(folder) == []
    assert validate(archive) == []
    assert validate(folder / "Open.ssd") == []
    assert variants(archive) == ["Open.ssd", "SystemStructure.ssd"]


def test_round_trip_gives_the_same_system_and_the_same_bytes(tmp_path, fmus):
    folder = write(tmp_path / "pkg", fmus, closed_loop(), open_loop())
    for system in (closed_loop(), open_loop()):
        read = load(folder, system.variant)
        assert read == system
        assert ssd_bytes(read) == ssd_bytes(system)
        assert read.source_path(read.component("gain")) == folder / GAIN_FMU
    assert load(folder).default_experiment == DefaultExperiment(0.0, 1.0, 1e-3, "jacobi")


def test_writer_declares_missing_units_and_keeps_foreign_annotations(tmp_path, fmus):
    note = Annotation("com.example", '<ex:Note xmlns:ex="urn:ex" a="1"/>')
    bare = replace(closed_loop(), units=(), annotations=(note,))
    folder = write(tmp_path / "pkg", fmus, bare)
    read = load(folder)
    assert read == bare.with_declared_units()
    assert {u.name for u in read.units} == {"rad", "rad/s"}
    assert read.annotations == bare.annotations
    assert b"<ssc:Unit name=\"1/s\">" in (folder / "resources" / "gain.ssv").read_bytes()


def test_output_is_deterministic(tmp_path, fmus):
    first = write(tmp_path / "a.ssp", fmus, closed_loop(), open_loop()).read_bytes()
    second = write(tmp_path / "b.ssp", fmus, closed_loop(), open_loop()).read_bytes()
    assert first == second
    assert ssv_bytes(closed_loop().elements[0].parameter_bindings[0].parameter_set).count(b"1/s") == 2


def test_vendor_annotations_carry_the_step_for_each_tool(tmp_path, fmus):
    text = ssd_bytes(replace(closed_loop(), default_experiment=DefaultExperiment(0.0, 1.0, 1.3e-4))).decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.00013000000000000002"/>' in text  # libcosim truncates
    assert '<oms:FixedStepMaster description="oms-ma" stepSize="0.00013"/>' in text
    assert '<wcfmi:FixedStepMaster algorithm="gauss-seidel" stepSizeNanoseconds="130000"/>' in text
    assert text.count("xmlns:osp") == 1 and text.index("xmlns:osp") < text.index("<ssd:System ")


@pytest.mark.parametrize("archive", [False, True])
def test_libcosimpy_loads_the_written_package_and_applies_component_parameters(tmp_path, fmus, archive):
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    step = 130_000  # ns: 0.00013 s would be truncated to 129 999 ns; the writer picks 0.00013000000000000002
    system = replace(closed_loop(), default_experiment=DefaultExperiment(0.0, 1.0, step / 1e9))
    path = write(tmp_path / ("pkg.ssp" if archive else "pkg"), fmus, system)
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.num_slaves() == 2
    execution.step(1)
    assert execution.status().current_time == step
    gain = execution.slave_index_from_instance_name("gain")
    integrator = execution.slave_index_from_instance_name("integrator")
    k = {v.name: v.reference for v in execution.slave_variables(gain)}[b"k"]
    x0 = {v.name: v.reference for v in execution.slave_variables(integrator)}[b"x0"]
    assert observer.last_real_values(gain, [k]) == [2.0]  # from resources/gain.ssv
    assert observer.last_real_values(integrator, [x0]) == [0.5]  # inline


def test_libcosim_limits_are_named_before_libcosim_meets_them(tmp_path, fmus):
    needs("libcosimpy")
    from libcosimpy import _internal as internal
    from libcosimpy.CosimExecution import CosimExecution

    assert libcosim_problems(closed_loop()) == []
    folder = write(tmp_path / "pkg", fmus, closed_loop(), open_loop())
    open_variant = load(folder, "Open")
    assert sorted({p.message for p in libcosim_problems(open_variant)}) == [
        "libcosim ignores system-level parameter bindings: bind at component level",
        "libcosim refuses connections to system connectors",
    ]
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(str(folder / "Open.ssd"))
    assert internal.get_last_error_message() == "No such node (<xmlattr>.startElement)"
    # SSP takes the direction from the kinds, libcosim from the order: valid here, a trap there
    reversed_loop = replace(closed_loop(), connections=(Connection("integrator", "u", "gain", "y"),
                                                        Connection("integrator", "x", "gain", "u")))
    assert validate(write(tmp_path / "reversed", fmus, reversed_loop)) == []
    assert [p.message for p in libcosim_problems(reversed_loop)] == [
        "libcosim takes the start as the output: write this connection output first"]


def test_load_unpacks_only_into_the_run_folder(tmp_path, fmus):
    archive = write(tmp_path / "made" / "pkg.ssp", fmus)
    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    before_parent = sorted(p.name for p in tmp_path.iterdir())
    assert validate(archive) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == before_parent  # validating writes nothing
    system = load(archive, workdir=sandbox / "run")
    assert system.root == sandbox / "run"
    assert sorted(p.name for p in tmp_path.iterdir()) == before_parent
    assert [p.name for p in sandbox.iterdir()] == ["run"]
    assert (sandbox / "run" / GAIN_FMU).is_file()
    with zipfile.ZipFile(archive) as zf:
        assert sorted(str(p.relative_to(sandbox / "run")) for p in (sandbox / "run").rglob("*") if p.is_file()) \
            == sorted(zf.namelist())
    with pytest.raises(FileExistsError, match="is not empty"):
        load(archive, workdir=sandbox / "run")  # never over files already there


# --- broken systems: semantic problems, each with its file and line ---------------------------------------------

def test_unknown_component(tmp_path, fmus):
    system = replace(closed_loop(), connections=(Connection("gian", "y", "integrator", "u"),
                                                  Connection("integrator", "x", "gain", "u")))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.file == f"{folder}/SystemStructure.ssd"
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'startElement="gian"')
    assert "unknown component 'gian'" in problem.message


def test_unknown_connector(tmp_path, fmus):
    system = replace(closed_loop(), connections=(Connection("gain", "out", "integrator", "u"),
                                                  Connection("integrator", "x", "gain", "u")))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'startConnector="out"')
    assert "unknown connector 'out' of component 'gain'" in problem.message


def test_connector_that_the_fmu_lacks(tmp_path, fmus):
    gain = closed_loop().elements[0]
    system = replace(closed_loop(), elements=(replace(gain, connectors=(*gain.connectors, Connector("z", "output"))),
                                              closed_loop().elements[1]))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'name="z"')
    assert f"{GAIN_FMU} has no variable 'z'" in problem.message


def test_unit_mismatch_between_connected_ends(tmp_path, fmus):
    loop = closed_loop()
    # the integrator's own angle fed back to its rate input: rad into rad/s
    system = replace(loop, connections=(Connection("integrator", "x", "integrator", "u"),))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'startElement="integrator"')
    assert "unit 'rad' [rad] disagrees with 'rad/s' [s-1.rad]" in problem.message


def test_unit_mismatch_between_connector_and_fmu(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    wrong = replace(gain, connectors=(Connector("u", "input", unit="rad/s"), gain.connectors[1]))
    folder = write(tmp_path / "pkg", fmus, replace(closed_loop(), elements=(wrong, integrator)))
    problems = validate(folder)
    assert [p.line for p in problems] == sorted([
        line_of(folder / "SystemStructure.ssd", 'name="u"'),
        line_of(folder / "SystemStructure.ssd", 'endConnector="u"', 2),
    ])
    assert "of the FMU's variable" in problems[0].message and "at the other end" in problems[1].message


def test_units_agree_by_exponents_not_by_name(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    in_hertz = ParameterBinding(ParameterSet("hz", (Parameter("k", 2.0, unit="Hz"),)))
    hertz = replace(gain, parameter_bindings=(in_hertz,))
    assert validate(write(tmp_path / "pkg", fmus, replace(closed_loop(), elements=(hertz, integrator)))) == []


def test_output_connected_to_output(tmp_path, fmus):
    system = replace(closed_loop(), connections=(Connection("gain", "y", "integrator", "x"),
                                                  Connection("integrator", "x", "gain", "u")))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'endConnector="x"')
    assert "gain.y (output) → integrator.x (output): a connection must join an output to an input" in problem.message


def test_input_driven_twice(tmp_path, fmus):
    again = Connection("gain", "y", "integrator", "u")
    system = replace(closed_loop(), connections=(*closed_loop().connections, again))
    folder = write(tmp_path / "pkg", fmus, system)
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'endElement="integrator"', 2)
    assert "integrator.u is driven by 2 connections" in problem.message


def test_missing_fmu(tmp_path, fmus):
    folder = write(tmp_path / "pkg", fmus, drop=(INTEGRATOR_FMU,))
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'name="integrator"')
    assert f"FMU '{INTEGRATOR_FMU}' of component 'integrator' is missing from the package" in problem.message


def test_duplicate_component_and_connector_names(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    twin = replace(integrator, connectors=(*integrator.connectors, integrator.connectors[0]), parameter_bindings=())
    system = replace(closed_loop(), elements=(gain, integrator, replace(twin, name="gain")))
    folder = write(tmp_path / "pkg", fmus, system)
    messages = [p.message for p in validate(folder)]
    assert "component name 'gain' is already used (line 5)" in messages[0]
    assert any("connector of 'gain' name 'u' is already used" in m for m in messages)


def test_duplicate_variant_names(tmp_path, fmus):
    folder = write(tmp_path / "pkg", fmus, closed_loop(), replace(open_loop(), structure_name="decay"))
    problems = validate(folder)
    assert [(Path(p.file).name, p.line) for p in problems] == [("Open.ssd", 2), ("SystemStructure.ssd", 2)]
    assert all("variant name 'decay' is used by 2 SSD files" in p.message for p in problems)


def test_parameters_that_do_not_resolve(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    wrong = ParameterSet("wrong", (Parameter("gain", 1.0), Parameter("y", 1.0), Parameter("k", 1, type="Integer")))
    folder = write(tmp_path / "pkg", fmus,
                   replace(closed_loop(), elements=(replace(gain, parameter_bindings=(ParameterBinding(wrong),)),
                                                    integrator),
                           parameter_bindings=(ParameterBinding(ParameterSet("s", (Parameter("nobody.k", 1.0),))),)))
    problems = validate(folder)
    ssd = folder / "SystemStructure.ssd"
    assert [(p.line, p.message) for p in problems] == [
        (line_of(ssd, 'name="nobody.k"'), "parameter 'nobody.k' names no system connector and no 'element.variable'"),
        (line_of(ssd, 'name="gain"', 2), f"parameter 'gain' of component 'gain': {GAIN_FMU} has no variable 'gain'"),
        (line_of(ssd, 'name="y"', 2),
         "parameter 'y' of component 'gain': the FMU's variable is a continuous output, not a parameter or input"),
        (line_of(ssd, 'name="k"'),
         "parameter 'k' of component 'gain': the value is Integer but the FMU's variable is Real"),
    ]


def test_parameter_problem_in_an_ssv_file_names_that_file(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    bad = ParameterBinding(ParameterSet("bad", (Parameter("k", 2.0, unit="rad"),)), source="resources/bad.ssv")
    folder = write(tmp_path / "pkg", fmus, replace(closed_loop(), elements=(replace(gain, parameter_bindings=(bad,)),
                                                                            integrator)))
    problem = only_problem(validate(folder))
    assert problem.file == f"{folder}/resources/bad.ssv"
    assert problem.line == line_of(folder / "resources" / "bad.ssv", 'name="k"')


def test_kind_that_contradicts_the_fmu(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    flipped = replace(gain, connectors=(Connector("u", "output", unit="rad"), gain.connectors[1]))
    folder = write(tmp_path / "pkg", fmus, replace(closed_loop(), elements=(flipped, integrator), connections=()))
    problem = only_problem(validate(folder))
    assert "connector 'u' of component 'gain': declared output but the FMU's variable is input" in problem.message


def test_three_errors_in_one_file_report_three_and_load_raises_once_with_all(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    system = replace(
        closed_loop(),
        elements=(gain, integrator, replace(integrator, parameter_bindings=())),  # duplicate name
        connections=(Connection("gain", "y", "integrator", "x"),  # output → output
                     Connection("ghost", "x", "gain", "u")),  # unknown component
    )
    folder = write(tmp_path / "pkg", fmus, system)
    problems = validate(folder)
    assert len(problems) == 3, "\n".join(map(str, problems))
    assert all(p.file.endswith("SystemStructure.ssd") and p.line for p in problems)
    with pytest.raises(SspError) as caught:
        load(folder)
    assert caught.value.problems == tuple(problems)
    assert isinstance(caught.value, ValueError)
    assert str(caught.value).startswith("3 problems in the SSP system:\n  ")


def test_experiment_and_step_problems(tmp_path, fmus):
    backwards = DefaultExperiment(2.0, 1.0, 1.5e-10)
    folder = write(tmp_path / "pkg", fmus, replace(closed_loop(), default_experiment=backwards))
    messages = [p.message for p in validate(folder)]
    assert any("stop time 1.0 s is not after start time 2.0 s" in m for m in messages)
    text = (folder / "SystemStructure.ssd").read_text().replace('stepSizeNanoseconds="0"', 'stepSizeNanoseconds="7"')
    (folder / "SystemStructure.ssd").write_text(text)
    assert any("the vendor annotations disagree on the step size" in p.message for p in validate(folder))


def test_source_outside_the_package_is_refused(tmp_path, fmus):
    gain, integrator = closed_loop().elements
    outside = replace(integrator, source="../x.fmu")
    folder = write(tmp_path / "pkg", fmus, replace(closed_loop(), elements=(gain, outside)))
    problem = only_problem(validate(folder))
    assert "component source '../x.fmu' must be a relative path inside the package" in problem.message


def test_missing_parameter_file(tmp_path, fmus):
    folder = write(tmp_path / "pkg", fmus)
    (folder / "resources" / "gain.ssv").unlink()
    problem = only_problem(validate(folder))
    assert problem.line == line_of(folder / "SystemStructure.ssd", 'source="resources/gain.ssv"')
    assert "parameter source 'resources/gain.ssv' does not exist" in problem.message


def test_connectors_of_every_type_are_valid_ssp():
    """An Enumeration connector names its enumeration type (SSP 1.0 requires it); every type passes the XSDs."""
    from lxml import etree

    from wcfmi.ssp.xmlsafe import schema_problems

    connectors = tuple(Connector(f"u_{kind}", "input", kind, "rad" if kind == "Real" else None,
                                 enumeration="Colors" if kind == "Enumeration" else None)
                       for kind in ("Real", "Integer", "Boolean", "String", "Enumeration"))
    system = System("types", elements=(Component("types", "resources/Types.fmu", connectors=connectors),))
    document = etree.ElementTree(etree.fromstring(ssd_bytes(system)))
    assert schema_problems(document, "SystemStructure.ssd") == []
    assert b'<ssc:Enumeration name="Colors"/>' in ssd_bytes(system)
    nameless = replace(system, elements=(Component("types", "resources/Types.fmu",
                                                   connectors=(Connector("u_e", "input", "Enumeration"),)),))
    with pytest.raises(SspError, match="enumeration type"):
        ssd_bytes(nameless)
    binary = replace(system, elements=(Component("types", "resources/Types.fmu",
                                                 connectors=(Connector("u_x", "input", "Binary"),)),))
    with pytest.raises(SspError, match=r"connector type 'Binary': wcfmi writes the FMI 2\.0 types"):
        ssd_bytes(binary)  # the reader refuses it: what the writer writes, the reader reads


def every_type() -> System:
    """A system with a connector and a parameter (inline and in an .ssv) of every type the writer writes."""
    kinds = ("Real", "Integer", "Boolean", "String", "Enumeration")
    connectors = (*(Connector(f"u_{k}", "input", k, "rad" if k == "Real" else None,
                              enumeration="Colors" if k == "Enumeration" else None) for k in kinds),
                  Connector("y", "output", None, description="typed by the FMU"))
    values = (Parameter("p_Real", 1.5, "Real", "rad"), Parameter("p_inf", -math.inf, "Real"),
              Parameter("p_tiny", 5e-324, "Real"), Parameter("p_Integer", -2147483648, "Integer"),
              Parameter("p_Boolean", True, "Boolean"), Parameter("p_false", False, "Boolean"),
              Parameter("p_String", "x < y & \"z\" ü", "String"), Parameter("p_empty", "", "String"),
              Parameter("p_Enumeration", "blue", "Enumeration"))
    component = Component("types", "resources/Types.fmu", connectors=connectors, parameter_bindings=(
        ParameterBinding(ParameterSet("inline", values)),
        ParameterBinding(ParameterSet("file", values, description="every type"), source="resources/types.ssv")))
    return System("types", elements=(component,), connectors=connectors[:1],
                  parameter_bindings=(ParameterBinding(ParameterSet("system", values), prefix="types."),),
                  default_experiment=DefaultExperiment(0.0, 1.0, 0.1))


def test_every_type_the_writer_writes_is_read_back_equal(tmp_path):
    """SSD connectors and SSV values of every type, inline and in a file: read back equal (issue 22, item 5)."""
    from wcfmi.ssp.package import open_package
    from wcfmi.ssp.read import read_system

    system = every_type()
    for destination in (tmp_path / "pkg", tmp_path / "pkg.ssp"):
        write_ssp(destination, [system])
        with open_package(destination) as package:
            read, problems = read_system(package, "SystemStructure.ssd")
        assert problems == []
        assert read == system.with_declared_units()
        component = read.component("types")
        assert component.connector("u_Enumeration").enumeration == "Colors"
        assert [p.value for p in component.parameter_bindings[1].parameter_set.parameters] == [
            p.value for p in system.elements[0].parameter_bindings[1].parameter_set.parameters]
        assert ssd_bytes(read) == ssd_bytes(system)


def test_an_enumeration_value_is_its_item_name():
    with pytest.raises(SspError, match="an Enumeration value is the name of its item, got 3"):
        ssv_bytes(ParameterSet("s", (Parameter("e", 3, "Enumeration"),)))
    with pytest.raises(SspError, match="parameter type 'Binary'"):
        ssv_bytes(ParameterSet("s", (Parameter("b", "00ff", "Binary"),)))
