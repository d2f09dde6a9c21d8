"""The documents hold together: README is a map of at most 1,500 words, every link resolves, and every figure on
docs/performance.md is a benchmark's own output under its command (bench/report.py writes that page)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", ROOT / "ssp" / "README.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"\]\((?P<target>[^)#\s]+)(?:#[^)]*)?\)")

sys.path.insert(0, str(ROOT / "bench"))
import report  # noqa: E402  (bench/ is no package: the report's own parser of the page)


def test_readme_is_a_map_of_at_most_1500_words() -> None:
    assert len((ROOT / "README.md").read_text(encoding="utf-8").split()) <= 1500


@pytest.mark.parametrize("page", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path) -> None:
    targets = [m["target"] for m in LINK.finditer(page.read_text(encoding="utf-8"))]
    missing = [t for t in targets if "://" not in t and not (page.parent / t).exists()]
    assert missing == []


def test_performance_page_holds_only_benchmark_output() -> None:
    """Outside its header, the page is sections that bench/report.py wrote: a registered benchmark's command (with
    its arguments), the run's date, commit, build and load, and the output verbatim."""
    text = (ROOT / "docs" / "performance.md").read_text(encoding="utf-8")
    sections = list(report.SECTION.finditer(text))
    assert sections, "docs/performance.md has no benchmark section: run make bench"
    outside = report.SECTION.sub("", text)
    assert outside.strip().startswith(report.HEADER.strip())
    assert re.sub(r"\s+", " ", outside[len(report.HEADER):].strip()) in ("", *[
        f"Not run yet: {', '.join(n for n in report.BENCHES if n not in {m['name'] for m in sections})}."])
    for match in sections:
        name = match["name"]
        assert name in report.BENCHES
        assert f"`python bench/{report.SCRIPTS.get(name, name)}.py" in match.group(0)
        assert re.search(r"UTC, commit \S+, .+ build, load average [\d.]+ before, [\d.]+ after", match.group(0))
