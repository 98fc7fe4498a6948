"""The documentation stands alone: its links and paths resolve inside the repository.

* Every relative markdown link and every backticked repository path in README.md and
  docs/*.md names a file or directory of the repository.
* No tracked text file refers to the project's external inputs (``../shared``, the spec and
  conventions files, the paper's text file): the paper is cited by authors, title and year,
  and the controller's description is docs/controller.md.
* Every ``controller.md §n`` reference anywhere names a section that docs/controller.md has.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from test.package_surface import ROOT

DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
CONTROLLER_DOC = ROOT / 'docs' / 'controller.md'
#: Path prefixes that name things outside the repository (a colcon workspace, run outputs).
NOT_IN_REPO = ('install/', 'build/', 'log/', 'share/', 'lib/', 'src/', 'bags/', 'out/')
#: File endings that make a backticked token a path even without a known top-level folder.
PATH_SUFFIXES = ('.md', '.py', '.yaml', '.rviz', '.png', '.txt', '.cfg', '.xml')
#: Where a path written in a document may be relative to (besides the document's folder).
BASES = (ROOT, ROOT / 'hybrid_nav_ros')
EXTERNAL = re.compile(r'\.\./shared|SPEC\.md|CONVENTIONS\.md|paper\.txt|REAL_WORLD\.md'
                      r'|\bSPEC §|\bCONVENTIONS §')


def links(text: str) -> list[str]:
    """Relative targets of markdown links and images (anchors and URLs left out)."""
    targets = re.findall(r'\]\(([^)\s]+)\)', text)
    return [t.split('#')[0] for t in targets
            if not re.match(r'[a-z]+:', t) and not t.startswith('#')]


def backticked_paths(text: str) -> list[str]:
    """Backticked tokens that are repository paths (``config/worlds/``, ``docs/design.md``)."""
    top = {p.name for p in ROOT.iterdir() if not p.name.startswith('.')}
    found = []
    for token in re.findall(r'`([^`\s]+)`', text):
        if not re.fullmatch(r'[\w.\-]+(/[\w.\-]+)*/?', token) or token.startswith(NOT_IN_REPO):
            continue
        first = token.split('/')[0]
        if ('/' in token and first in top) or token.endswith(PATH_SUFFIXES) and '/' in token:
            found.append(token)
    return found


def resolves(doc: Path, target: str) -> bool:
    """Whether ``target`` exists relative to the document or a base folder."""
    return any((base / target).exists() for base in (doc.parent, *BASES))


@pytest.mark.parametrize('doc', DOCS, ids=lambda p: p.name)
def test_every_link_and_path_resolves(doc: Path) -> None:
    text = doc.read_text()
    missing = [t for t in links(text) + backticked_paths(text) if not resolves(doc, t)]
    assert missing == []


def test_the_path_scan_finds_paths() -> None:
    """The extractor is not vacuous: README names config/worlds/ and docs/benchmarks.md."""
    text = (ROOT / 'README.md').read_text()
    assert 'docs/benchmarks.md' in links(text)
    assert 'config/worlds/' in backticked_paths(text)
    assert not resolves(ROOT / 'README.md', 'docs/nonexistent.md')


def tracked_text_files() -> list[Path]:
    """Tracked files that are text (binary figures left out)."""
    names = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    return [ROOT / n for n in names if not n.endswith(('.png', '.mcap', '.db3'))
            and (ROOT / n).is_file()]


def test_nothing_refers_to_the_external_inputs() -> None:
    this = Path(__file__).resolve()
    offenders = [f'{path.relative_to(ROOT)}:{number}'
                 for path in tracked_text_files() if path != this
                 for number, line in enumerate(path.read_text().splitlines(), 1)
                 if EXTERNAL.search(line)]
    assert offenders == []


def controller_sections() -> set[str]:
    """Section numbers of docs/controller.md: headings '## 5.' / '### 5.2' and '**7a ...'."""
    text = CONTROLLER_DOC.read_text()
    sections = set(re.findall(r'^#{2,3} (\d+(?:\.\d+)?)\.? ', text, re.MULTILINE))
    sections |= set(re.findall(r'\*\*(\d+(?:\.\d+)?[ab]?)[ *]', text))
    return sections


def test_every_controller_md_section_reference_exists() -> None:
    sections = controller_sections()
    assert {'1', '3.4', '5.2', '6.4', '7a', '8.7'} <= sections
    missing = []
    for path in tracked_text_files() + [CONTROLLER_DOC]:
        for ref in re.findall(r'controller\.md §(\d+(?:\.\d+)?[ab]?)', path.read_text()):
            if ref not in sections:
                missing.append(f'{path.relative_to(ROOT)}: §{ref}')
    assert missing == []
