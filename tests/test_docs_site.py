"""The documentation site builds (`mkdocs build --strict`, mkdocs.yml at the root): a broken
internal link, a page the nav names that is missing, or a docstring mkdocstrings cannot render is
a warning, and a warning fails the build, so a stale page fails the suite. Needs the `test` extra
(mkdocs, mkdocstrings-python)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(config),
         "--site-dir", str(site)],
        capture_output=True, text=True, timeout=300, cwd=config.parent,
    )  # fmt: skip


def _nav_files(nav) -> list[str]:
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += _nav_files(value) if isinstance(value, list) else [value]
    return out


def test_site_builds_strict(tmp_path):
    site = tmp_path / "site"
    done = _build(ROOT / "mkdocs.yml", site)
    assert done.returncode == 0, done.stdout + done.stderr
    # the guide's pages are built, the env's specification and the API come from the docstrings
    env_page = (site / "guide" / "environment" / "index.html").read_text()
    assert "Action Space" in env_page and "ShoulderR" in env_page  # lorm.envs.LormEnv's tables
    api_page = (site / "guide" / "api" / "index.html").read_text()
    assert 'id="lorm.api.train"' in api_page and 'id="lorm.controller.Controller"' in api_page
    assert (site / "RESULTS" / "index.html").is_file()
    assert (site / "notebook" / "index.html").is_file()


def test_every_guide_page_is_in_the_nav():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = set(_nav_files(config["nav"]))
    guide = {f"guide/{p.name}" for p in (ROOT / "docs" / "guide").glob("*.md")}
    assert guide <= nav, sorted(guide - nav)
    assert {"index.md", "RESULTS.md", "REPRODUCTION.md", "CLI.md", "notebook/index.md"} <= nav


def test_a_broken_link_fails_the_build(tmp_path):
    """The site's own settings turn a link to a missing page into a failed build."""
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# home\n\nSee [the guide](guide/missing.md).\n")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    keep = {k: config[k] for k in ("site_name", "strict", "validation", "markdown_extensions")}
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump({**keep, "docs_dir": "docs"}))
    done = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert done.returncode != 0
    assert "guide/missing.md" in done.stdout + done.stderr
    shutil.rmtree(tmp_path / "site", ignore_errors=True)
