"""The bundled case files and study files (suites), found from any working directory.

Both are package data of the installed distribution: the suites live in
``validation/suites/``, the case files in the repository's ``cases/`` folder, which a wheel
installs as ``validation/cases/`` (``pyproject.toml`` maps it there). In a checkout or an
editable install the case files are read from ``cases/`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from flexmodes.cases import load_case

_PACKAGE = Path(__file__).resolve().parent

#: The folder of the bundled study files.
SUITES_DIR = _PACKAGE / "suites"


def cases_dir() -> Path:
    """The folder of the bundled case files (installed copy first, then the checkout's)."""
    installed = _PACKAGE / "cases"
    if installed.is_dir():
        return installed
    return _PACKAGE.parent / "cases"


def _stems(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.toml"))


def case_names() -> list[str]:
    """Names (file stems) of the bundled case files, sorted."""
    return _stems(cases_dir())


def suite_names() -> list[str]:
    """Names of the bundled suites, sorted."""
    return _stems(SUITES_DIR)


def case_path(name: str) -> Path:
    """The path of the bundled case ``name`` (a file stem such as ``two_link_paper``, with or
    without ``.toml``).

    Raises
    ------
    KeyError
        If there is no such bundled case; the message lists the ones there are.
    """
    stem = name[:-5] if name.endswith(".toml") else name
    path = cases_dir() / f"{stem}.toml"
    if stem not in case_names():
        raise KeyError(f"no bundled case {name!r}; bundled: {', '.join(case_names())}")
    return path


@dataclass(frozen=True)
class BundledCase:
    """One bundled case file, for listings.

    Attributes
    ----------
    name : str
        File stem.
    title : str
        The case's ``name``.
    links : int
    path : Path
    description : str
    """

    name: str
    title: str
    links: int
    path: Path
    description: str


def bundled_cases() -> list[BundledCase]:
    """Every bundled case with its title and number of links."""
    out = []
    for stem in case_names():
        path = cases_dir() / f"{stem}.toml"
        arm = load_case(path)
        out.append(BundledCase(stem, arm.name, arm.n_links, path, arm.description))
    return out
