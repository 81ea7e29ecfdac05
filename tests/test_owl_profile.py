"""The ontology as Protégé and the OWL API see it (ontology/owl_profile.py).

Every ``ontology/*.ttl`` (and each file named in ``$ROBOHOW_OWL_CHECK``), opened on its own by
the OWL API with its imports resolved offline through ``ontology/catalog-v001.xml``, is OWL 2
DL and consistent.  One JVM run checks them all, together with three small files that show the
check can fail.  Needs a JDK and the OWL API jars (``make setup`` fetches them; so does the
first run, with Maven); skipped, saying why, when neither can be had.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import rdflib
from rdflib import OWL, RDF

from ontology.kb import SHIPPED_FILES
from ontology.owl_profile import (
    CATALOG,
    ONTOLOGY_DIR,
    OwlApiUnavailableError,
    check_files,
    extra_files,
    files_to_check,
    shipped_ontology_files,
)

REPO = Path(__file__).resolve().parents[1]
CORE = "https://robohow.invalid/ontology"
HEADER = f"""@prefix rh: <{CORE}#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix dcterms: <http://purl.org/dc/terms/> .
"""
CHECKED = files_to_check()


def _ontology_and_imports(path: Path) -> tuple[str, set[str]]:
    g = rdflib.Graph().parse(path, format="turtle")
    (onto,) = g.subjects(RDF.type, OWL.Ontology)
    return str(onto), {str(o) for o in g.objects(onto, OWL.imports)}


def _catalog_entries() -> dict[str, Path]:
    ns = "{urn:oasis:names:tc:entity:xmlns:xml:catalog}"
    root = ET.parse(CATALOG).getroot()
    return {e.get("name"): (CATALOG.parent / e.get("uri")).resolve() for e in root.iter(f"{ns}uri")}


@pytest.fixture(scope="module")
def broken(tmp_path_factory) -> dict[str, Path]:
    """Files the checker must reject, each for one reason."""
    d = tmp_path_factory.mktemp("owl-profile")
    files = {
        "undeclared": HEADER + f"<{CORE}/layer/t1> a owl:Ontology ; owl:imports <{CORE}> .\n"
                               'rh:printer dcterms:source "a datasheet" .\n',
        "unresolved": HEADER + f"<{CORE}/layer/t2> a owl:Ontology ; owl:imports <{CORE}/nowhere> .\n",
    }
    out = {}
    for name, text in files.items():
        (d / f"{name}.ttl").write_text(text)
        out[name] = d / f"{name}.ttl"
    # a folder whose own catalog (read first, as Protégé does) sends the core IRI to another ontology
    wrong = d / "wrong_catalog"
    wrong.mkdir()
    (wrong / "other.ttl").write_text(HEADER + f"<{CORE}/layer/other> a owl:Ontology .\n")
    (wrong / "catalog-v001.xml").write_text(
        '<catalog prefer="public" xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog">\n'
        f'  <uri name="{CORE}" uri="other.ttl"/>\n</catalog>\n')
    (wrong / "importer.ttl").write_text(HEADER + f"<{CORE}/layer/t3> a owl:Ontology ; owl:imports <{CORE}> .\n")
    out["wrong_catalog"] = wrong / "importer.ttl"
    out["inconsistent"] = REPO / "examples" / "broken" / "inconsistent.ttl"
    return out


@pytest.fixture(scope="module")
def reports(broken):
    """One OWL API run over every checked file and the broken ones: path -> report."""
    files = [*CHECKED, *broken.values()]
    try:  # fetches the jars on first use
        return dict(zip(files, check_files(files)))
    except OwlApiUnavailableError as e:
        pytest.skip(str(e))


def test_every_ontology_file_is_checked():
    # a new ontology/*.ttl is checked without touching this test
    assert set(SHIPPED_FILES) <= set(shipped_ontology_files()) == set(ONTOLOGY_DIR.glob("*.ttl"))
    assert CHECKED[: len(shipped_ontology_files())] == shipped_ontology_files()


def test_extra_files_come_from_the_environment(monkeypatch, tmp_path):
    a, b = tmp_path / "a.ttl", tmp_path / "b.ttl"
    monkeypatch.setenv("ROBOHOW_OWL_CHECK", f"{a}{os.pathsep}{b}")
    assert extra_files() == [a, b]
    assert files_to_check()[-2:] == [a, b]


def test_catalog_maps_every_ontology_to_its_file():
    """Protégé resolves imports through the catalog: each ontology/*.ttl can be imported offline."""
    entries = _catalog_entries()
    for path in shipped_ontology_files():
        onto, imports = _ontology_and_imports(path)
        assert entries.get(onto) == path.resolve(), f"{path.name}: catalog-v001.xml lacks {onto}"
        missing = imports - set(entries)
        assert not missing, f"{path.name} imports {sorted(missing)}, which the catalog cannot resolve"
    for iri, target in entries.items():
        assert target.is_file(), f"catalog entry {iri} -> {target}: no such file"
        assert _ontology_and_imports(target)[0] == iri, f"catalog entry {iri} -> {target}: another ontology"


@pytest.mark.java
@pytest.mark.parametrize("path", CHECKED, ids=lambda p: p.name if p.parent == ONTOLOGY_DIR else str(p))
def test_owl2_dl_imports_resolved_and_consistent(reports, path):
    r = reports[path]
    assert r.ok, f"{path} as the OWL API sees it:\n  " + "\n  ".join(r.problems())
    onto, imports = _ontology_and_imports(path)
    assert r.ontology == onto
    # every owl:imports of the file was loaded, from a local file (the catalog's)
    resolved = {imported: doc for importer, imported, doc in r.imports if importer == onto}
    assert set(resolved) == imports
    for iri, doc in resolved.items():
        assert doc.startswith("file:"), f"{iri} was loaded from {doc}"
    assert r.consistent is True


@pytest.mark.java
def test_checker_reports_an_undeclared_annotation_property(reports, broken):
    r = reports[broken["undeclared"]]
    assert r.consistent is True and not r.unresolved
    assert len(r.violations) == 1, r.violations
    assert "undeclared annotation property" in r.violations[0]
    assert "http://purl.org/dc/terms/source" in r.violations[0]


@pytest.mark.java
def test_checker_reports_an_import_the_catalog_lacks(reports, broken):
    r = reports[broken["unresolved"]]
    assert [iri for iri, _ in r.unresolved] == [f"{CORE}/nowhere"]
    assert "not in the catalog" in r.unresolved[0][1]
    assert not r.ok


@pytest.mark.java
def test_checker_reports_a_catalog_entry_that_loads_another_ontology(reports, broken):
    r = reports[broken["wrong_catalog"]]
    assert [iri for iri, _ in r.unresolved] == [CORE]
    assert "other.ttl" in r.unresolved[0][1] and f"{CORE}/layer/other" in r.unresolved[0][1]


@pytest.mark.java
def test_checker_reports_an_inconsistent_file(reports, broken):
    r = reports[broken["inconsistent"]]
    assert r.consistent is False and not r.unresolved and not r.violations
    assert r.problems() == ["inconsistent (HermiT, through the OWL API)"]
