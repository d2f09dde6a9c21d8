"""wcfmi.ssp refuses hostile or broken packages (no FMU needed): escaping zip entries, symbolic links, DOCTYPEs
and entity expansion, malformed XML, schema violations, unsupported constructs; and it writes nothing."""

import stat
import time
import warnings
import zipfile
from pathlib import Path

import pytest

from conftest import needs

needs("lxml")

from wcfmi.errors import SspError  # noqa: E402
from wcfmi.ssp import load, validate, variants  # noqa: E402

NAMESPACES = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
              'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
              'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


def ssd(body: str = "", *, name: str = "empty", head: str = "") -> str:
    """An SSD document around ``body`` (the System's content), ``head`` between the declaration and the root."""
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n{head}'
            f'<ssd:SystemStructureDescription {NAMESPACES} version="1.0" name="{name}">\n'
            f'<ssd:System name="{name}">\n{body}</ssd:System>\n</ssd:SystemStructureDescription>\n')


def folder_with(tmp_path: Path, files: dict[str, str | bytes]) -> Path:
    folder = tmp_path / "pkg"
    for name, content in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(content.encode() if isinstance(content, str) else content)
    return folder


def snapshot(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


BILLION_LAUGHS = """<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
"""


def test_an_empty_valid_system_validates(tmp_path):
    assert validate(folder_with(tmp_path, {"SystemStructure.ssd": ssd()})) == []


def test_malformed_xml_names_file_and_line(tmp_path):
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd("<ssd:Elements>\n<ssd:Component name='a'>\n")})
    problems = validate(folder)
    assert problems and all(p.file == f"{folder}/SystemStructure.ssd" for p in problems)
    assert problems[0].line == 6 and "malformed XML: Opening and ending tag mismatch" in problems[0].message


def test_billion_laughs_is_refused_without_expanding(tmp_path):
    body = '<ssd:Connectors><ssd:Connector name="&lol9;" kind="input"/></ssd:Connectors>\n'
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd(body, head=BILLION_LAUGHS)})
    started = time.perf_counter()
    problems = validate(folder)
    assert time.perf_counter() - started < 1.0
    assert [(p.line, p.message) for p in problems] == [
        (2, "a DOCTYPE is not allowed in SSP files (entity expansion is refused)")]
    with pytest.raises(SspError, match="DOCTYPE is not allowed"):
        load(folder)


def test_external_entity_is_refused_in_a_parameter_file(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("do not read me")
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/></ssd:ParameterBindings>\n')
    ssv = (f'<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY xxe SYSTEM "{secret.as_uri()}">]>\n'
           f'<ssv:ParameterSet {NAMESPACES} version="1.0" name="p"><ssv:Parameters>'
           '<ssv:Parameter name="&xxe;"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>\n')
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd(binding), "p.ssv": ssv})
    (problem,) = validate(folder)
    assert (problem.file, problem.line) == (f"{folder}/p.ssv", 2)
    assert "DOCTYPE is not allowed" in problem.message and "do not read me" not in problem.message


def test_doctype_in_an_fmu_model_description_is_refused(tmp_path):
    fmu = tmp_path / "Evil.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", f'<?xml version="1.0"?>\n{BILLION_LAUGHS}<fmiModelDescription/>')
    elements = '<ssd:Elements><ssd:Component name="evil" source="Evil.fmu"/></ssd:Elements>\n'
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd(elements), "Evil.fmu": fmu.read_bytes()})
    (problem,) = validate(folder)
    assert problem.line == 4
    assert "FMU 'Evil.fmu' of component 'evil' cannot be read" in problem.message and "DOCTYPE" in problem.message


def hostile_archive(path: Path) -> Path:
    """A package whose valid SSD comes with entries that would land outside the extraction folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings(), zipfile.ZipFile(path, "w") as zf:
        warnings.simplefilter("ignore", UserWarning)  # zipfile warns of the duplicate, which is the point
        zf.writestr("SystemStructure.ssd", ssd())
        for name in ("../evil.txt", "/tmp/evil.txt", "resources/../../evil.txt", "..\\evil.txt", "C:/evil.txt",
                     "SystemStructure.ssd"):
            zf.writestr(zipfile.ZipInfo(name), "pwned")
        link = zipfile.ZipInfo("resources/link")
        link.external_attr = (stat.S_IFLNK | 0o777) << 16
        zf.writestr(link, "/etc/passwd")
    return path


def test_zip_entries_escaping_the_extraction_folder_are_refused(tmp_path):
    archive = hostile_archive(tmp_path / "made" / "evil.ssp")
    problems = validate(archive)
    assert all((p.file, p.line) == (str(archive), None) for p in problems)
    messages = [p.message for p in problems]
    for name in ("../evil.txt", "/tmp/evil.txt", "resources/../../evil.txt", "..\\\\evil.txt", "C:/evil.txt"):
        assert f"zip entry '{name}' escapes the extraction folder" in " ".join(messages)
    assert "zip entry 'SystemStructure.ssd' is a duplicate" in messages
    assert "zip entry 'resources/link' is a symbolic link" in messages
    with pytest.raises(SspError):
        variants(archive)


def test_nothing_is_written_outside_the_run_folder(tmp_path):
    archive = hostile_archive(tmp_path / "made" / "evil.ssp")
    run = tmp_path / "run"
    before, parent_before = snapshot(tmp_path), sorted(p.name for p in tmp_path.parent.iterdir())
    with pytest.raises(SspError) as caught:
        load(archive, workdir=run)
    assert len(caught.value.problems) == 7
    assert snapshot(tmp_path) == before  # not even the run folder: a refused archive is never unpacked
    assert sorted(p.name for p in tmp_path.parent.iterdir()) == parent_before
    assert not Path("/tmp/evil.txt").exists() or Path("/tmp/evil.txt").read_text() != "pwned"


def test_schema_violations_are_all_reported_with_prefixed_names(tmp_path):
    body = '<ssd:Connectors><ssd:Connector name="u" kind="sideways"/></ssd:Connectors>\n<ssd:Bogus/>\n'
    text = ssd(body).replace('version="1.0" name', 'version="2.0" name')
    folder = folder_with(tmp_path, {"SystemStructure.ssd": text})
    problems = validate(folder)
    assert [p.line for p in problems] == [2, 4, 5]
    assert all(p.message.startswith("not valid SSP 1.0: ") for p in problems)
    assert "'sideways' is not an element of the set" in problems[1].message
    assert "Element 'ssd:Bogus': This element is not expected" in problems[2].message


def test_unsupported_constructs_are_reported_not_dropped(tmp_path):
    body = ('<ssd:Elements>\n<ssd:System name="inner"/>\n<ssd:Component name="a" source="a.ssp" '
            'type="application/x-ssp-package"/>\n</ssd:Elements>\n'
            '<ssd:Connections>\n<ssd:Connection startConnector="x" endConnector="y">\n'
            '<ssc:LinearTransformation factor="2"/>\n</ssd:Connection>\n</ssd:Connections>\n')
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd(body)})
    messages = [(p.line, p.message) for p in validate(folder)]
    assert (5, "ssd:System (only FMU components, no nested systems) is not supported by wcfmi") in messages
    assert (6, "component type 'application/x-ssp-package' (only application/x-fmu-sharedlibrary) is not "
               "supported by wcfmi") in messages
    assert (10, "ssc:LinearTransformation on a connection is not supported by wcfmi") in messages


def test_a_libcosim_style_file_gives_its_step_and_keeps_foreign_annotations(tmp_path):
    experiment = ('<ssd:DefaultExperiment startTime="1"><ssd:Annotations>'
                  '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm '
                  'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
                  '<osp:FixedStepAlgorithm baseStepSize="1e-4"/></osp:Algorithm></ssc:Annotation>'
                  '<ssc:Annotation type="com.example"><ex:Thing xmlns:ex="urn:ex" n="1"/></ssc:Annotation>'
                  '</ssd:Annotations></ssd:DefaultExperiment>\n')
    text = ssd().replace("</ssd:SystemStructureDescription>", experiment + "</ssd:SystemStructureDescription>")
    system = load(folder_with(tmp_path, {"SystemStructure.ssd": text}))
    assert system.default_experiment is not None
    assert (system.default_experiment.start_time, system.default_experiment.step_size_ns) == (1.0, 100_000)
    assert [(a.type, a.content) for a in system.default_experiment.annotations] == [
        ("com.example", '<ex:Thing xmlns:ex="urn:ex" n="1"/>')]


def test_missing_paths_variants_and_default_variant(tmp_path):
    assert "no such SSP archive" in validate(tmp_path / "nowhere.ssp")[0].message
    folder = folder_with(tmp_path, {"Other.ssd": ssd(name="other")})
    assert [p.message for p in validate(folder)] == [
        "an SSP package must hold SystemStructure.ssd at its root"]
    missing = validate(folder, "RealDrive")[0].message
    assert "the package has no variant 'RealDrive.ssd'; it has ['Other.ssd']" in missing
    assert load(folder / "Other.ssd").name == "other"
    garbage = tmp_path / "garbage.ssp"
    garbage.write_bytes(b"not a zip")
    assert "not a readable zip archive" in validate(garbage)[0].message


def test_source_and_values_together_or_neither(tmp_path):
    bindings = ('<ssd:ParameterBindings>\n<ssd:ParameterBinding/>\n<ssd:ParameterBinding source="p.ssv">'
                '<ssd:ParameterValues/></ssd:ParameterBinding>\n</ssd:ParameterBindings>\n')
    folder = folder_with(tmp_path, {"SystemStructure.ssd": ssd(bindings)})
    assert [(p.line, p.message.rsplit(", not ", 1)[1]) for p in validate(folder)] == [(5, "neither"), (6, "both")]
