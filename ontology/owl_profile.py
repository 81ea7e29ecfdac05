"""The OWL 2 DL profile check of ontology files, as the OWL API (the library Protégé uses) sees them.

owlready2 and HermiT (``kb.py``) read an rdflib graph, so they neither resolve ``owl:imports``
nor check the OWL 2 DL profile.  This module runs ``owlapi/CheckProfile.java`` with the OWL
API 4.5 (the line Protégé 5 is built on) and HermiT for it, on every file in one JVM: each
file is opened on its own, its imports are resolved only through XML catalogs read by
Protégé's own catalog library (the ``catalog-v001.xml`` beside the file, then ``CATALOG``, so
a file kept elsewhere can import the shipped ontologies), never from the network
(``robohow.invalid`` cannot be fetched); its imports closure is checked against the OWL 2 DL
profile, and HermiT says whether it is consistent.

The jars come from Maven Central (``owlapi/pom.xml``, ``mvn dependency:copy-dependencies``)
into a cache outside the repository, keyed by the pom's contents; ``make setup`` fetches them.

    python -m ontology.owl_profile                  # every ontology/*.ttl
    python -m ontology.owl_profile my_robot.ttl     # other files, imports through the catalog
    python -m ontology.owl_profile --fetch          # only fetch the jars

``$ROBOHOW_OWL_CHECK`` adds files (separated by ``os.pathsep``) to what the first form and
the test (``tests/test_owl_profile.py``) check.  Needs ``java`` from a JDK (a source file is
launched) and, until the jars are cached, ``mvn``.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional, Sequence

ONTOLOGY_DIR = Path(__file__).resolve().parent
CATALOG = ONTOLOGY_DIR / "catalog-v001.xml"
OWLAPI_DIR = ONTOLOGY_DIR / "owlapi"
POM = OWLAPI_DIR / "pom.xml"
CHECKER = OWLAPI_DIR / "CheckProfile.java"
EXTRA_FILES_ENV = "ROBOHOW_OWL_CHECK"

__all__ = [
    "CATALOG",
    "EXTRA_FILES_ENV",
    "FileReport",
    "OwlApiUnavailableError",
    "check_files",
    "default_jar_dir",
    "extra_files",
    "fetch_jars",
    "files_to_check",
    "shipped_ontology_files",
]


class OwlApiUnavailableError(RuntimeError):
    """The checker cannot run here: no JDK, or no jars and no way to fetch them."""


@dataclass
class FileReport:
    """What the OWL API found in one file (with its imports closure)."""

    path: str
    ontology: Optional[str] = None
    imports: list[tuple[str, str, str]] = field(default_factory=list)  # importer, imported, document
    unresolved: list[tuple[str, str]] = field(default_factory=list)  # import IRI, why
    unparsed: list[str] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    consistent: Optional[bool] = None
    error: Optional[str] = None

    def problems(self) -> list[str]:
        out = [f"could not be checked: {self.error}"] if self.error else []
        out += [f"unresolved import {iri}: {why}" for iri, why in self.unresolved]
        out += [f"triple the OWL API could not read (Protégé drops it): {t}" for t in self.unparsed]
        out += [f"OWL 2 DL violation: {v}" for v in self.violations]
        if self.consistent is False:
            out.append("inconsistent (HermiT, through the OWL API)")
        elif self.consistent is None and not self.error:
            out.append("no consistency verdict")
        return out

    @property
    def ok(self) -> bool:
        return not self.problems()


def shipped_ontology_files() -> list[Path]:
    """Every Turtle file in ``ontology/``: a new platform or task file is checked as it lands."""
    return sorted(ONTOLOGY_DIR.glob("*.ttl"))


def extra_files(env: Optional[str] = None) -> list[Path]:
    """The files named by ``$ROBOHOW_OWL_CHECK`` (``os.pathsep``-separated)."""
    value = os.environ.get(EXTRA_FILES_ENV, "") if env is None else env
    return [Path(p) for p in value.split(os.pathsep) if p.strip()]


def files_to_check() -> list[Path]:
    return shipped_ontology_files() + extra_files()


def default_jar_dir() -> Path:
    """``$ROBOHOW_OWLAPI_DIR``, else ``$XDG_CACHE_HOME/robohow/owlapi/<pom hash>`` (``~/.cache``)."""
    env = os.environ.get("ROBOHOW_OWLAPI_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    key = hashlib.sha256(POM.read_bytes()).hexdigest()[:16]  # a new pom fetches anew
    return Path(base) / "robohow" / "owlapi" / key


def fetch_jars(jar_dir: Optional[Path] = None) -> Path:
    """The folder of the checker's jars, copied there by Maven unless already complete."""
    jar_dir = default_jar_dir() if jar_dir is None else Path(jar_dir)
    stamp = jar_dir / ".complete"
    if stamp.is_file():
        return jar_dir
    mvn = shutil.which("mvn")
    if mvn is None:
        raise OwlApiUnavailableError(f"the OWL API jars are not in {jar_dir} and Maven (mvn) is not "
                                     "installed to fetch them (make system-deps installs it)")
    jar_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".fetch-", dir=jar_dir.parent))
    try:
        proc = subprocess.run([mvn, "-q", "-B", "-f", str(POM), "dependency:copy-dependencies",
                               f"-DoutputDirectory={tmp}"], capture_output=True, text=True, timeout=1200)
        if proc.returncode != 0 or not any(tmp.glob("owlapi-*.jar")):
            tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
            raise OwlApiUnavailableError(f"Maven could not fetch the OWL API jars ({POM}):\n{tail}")
        (tmp / ".complete").write_text("copied by mvn dependency:copy-dependencies\n")
        if jar_dir.exists():  # an incomplete earlier fetch
            shutil.rmtree(jar_dir)
        os.replace(tmp, jar_dir)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return jar_dir


def _java() -> str:
    java = shutil.which("java")
    # `java File.java` compiles the source in memory: that needs a JDK, not a bare JRE
    if java is None or shutil.which("javac") is None:
        raise OwlApiUnavailableError("the OWL API check launches a Java source file and needs a JDK "
                                     "(java and javac; make system-deps installs one)")
    return java


def _unescape(field_: str) -> str:
    out, i = [], 0
    while i < len(field_):
        c = field_[i]
        if c == "\\" and i + 1 < len(field_):
            out.append({"t": "\t", "n": "\n", "r": "\r", "\\": "\\"}.get(field_[i + 1], field_[i + 1]))
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _parse(output: str) -> list[FileReport]:
    reports: list[FileReport] = []
    for line in output.splitlines():
        kind, *fields = [_unescape(f) for f in line.split("\t")]
        if kind == "FILE":
            reports.append(FileReport(path=fields[0]))
            continue
        if not reports or kind == "END":
            continue
        r = reports[-1]
        if kind == "ONTOLOGY":
            r.ontology = fields[0]
        elif kind == "IMPORT":
            r.imports.append((fields[0], fields[1], fields[2]))
        elif kind == "UNRESOLVED":
            r.unresolved.append((fields[0], fields[1]))
        elif kind == "UNPARSED":
            r.unparsed.append(fields[0])
        elif kind == "VIOLATION":
            r.violations.append(fields[0])
        elif kind == "CONSISTENT":
            r.consistent = fields[0] == "true"
        elif kind == "ERROR":
            r.error = fields[0]
    return reports


def check_files(files: Iterable[os.PathLike | str], catalogs: Sequence[os.PathLike | str] = (CATALOG,),
                jar_dir: Optional[Path] = None, timeout: float = 900) -> list[FileReport]:
    """Check ``files`` in one JVM; imports resolve through the catalog-v001.xml beside each
    file (as in Protégé), then through ``catalogs``.  One report per file, in order."""
    files = [Path(f) for f in files]
    java = _java()
    jars = fetch_jars(jar_dir)
    cmd = [java, "-cp", str(jars / "*"), str(CHECKER)]
    for c in catalogs:
        cmd += ["--catalog", str(c)]
    cmd += [str(f) for f in files]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    reports = _parse(proc.stdout)
    if proc.returncode != 0 or len(reports) != len(files):
        raise RuntimeError(f"the OWL API checker failed (exit {proc.returncode}):\n"
                           f"{proc.stderr.strip()[-3000:]}\n{proc.stdout.strip()[-2000:]}")
    return reports


def format_report(r: FileReport) -> str:
    lines = [f"{r.path}: {r.ontology or '(no ontology)'}"]
    resolved = dict.fromkeys((imported, doc) for _, imported, doc in r.imports)  # once each, in order
    lines += [f"  imports {imported} from {doc}" for imported, doc in resolved]
    problems = r.problems()
    lines += [f"  PROBLEM {p}" for p in problems]
    if not problems:
        lines.append("  OWL 2 DL, imports resolved offline, consistent")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ontology.owl_profile", description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", type=Path,
                    help=f"Turtle/OWL files (default: every ontology/*.ttl and ${EXTRA_FILES_ENV})")
    ap.add_argument("--catalog", action="append", type=Path,
                    help="XML catalog resolving owl:imports after the catalog-v001.xml beside each file "
                         f"(default: {CATALOG.relative_to(ONTOLOGY_DIR.parent)})")
    ap.add_argument("--fetch", action="store_true", help="only fetch the jars into the cache")
    args = ap.parse_args(argv)
    try:
        if args.fetch:
            print(f"OWL API jars in {fetch_jars()}")
            return 0
        reports = check_files(args.files or files_to_check(), args.catalog or (CATALOG,))
    except OwlApiUnavailableError as e:
        print(f"owl_profile: {e}", file=sys.stderr)
        return 2
    for r in reports:
        print(format_report(r))
    return 0 if all(r.ok for r in reports) else 1


if __name__ == "__main__":
    sys.exit(main())
