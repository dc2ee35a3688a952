"""The README and docs stand on their own: no paths outside the repository."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The paper the project implements, by its title.
PAPER_TITLE = ("Enhanced nonlinear dynamics and monitoring bifurcation morphing for the "
               "identification of parameter variations")


def test_no_document_points_outside_the_repository():
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text()
        assert not re.search(r"\bshared/|/work/", text), path.name


def test_readme_names_the_paper_by_its_title():
    assert PAPER_TITLE in " ".join(ROOT.joinpath("README.md").read_text().split())
