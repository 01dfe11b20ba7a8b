"""The documentation build fails on a warning, as CI runs it (``scripts/docs``, no ``--quiet``)."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _build(config: Path, site: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "scripts" / "docs"), "-f", str(config), "--site-dir", str(site), *extra],
                          capture_output=True, text=True, timeout=300)


def test_ci_builds_the_docs_without_quiet_and_a_planted_warning_fails_that_build(tmp_path):
    lines = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln.startswith("scripts/docs")]
    assert len(lines) == 1 and "--quiet" not in lines[0] and " -q" not in lines[0], lines
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# A page\n\nSee [the other page](other.md).\n")
    (docs / "other.md").write_text("# Other\n")
    config = tmp_path / "mkdocs.yml"
    config.write_text(f"site_name: planted\ndocs_dir: {docs}\n")
    clean = _build(config, tmp_path / "site")
    assert clean.returncode == 0, clean.stderr
    (docs / "other.md").unlink()  # the link now points at no page: MkDocs warns
    planted = _build(config, tmp_path / "site")
    assert planted.returncode != 0 and "Aborted with 1 warnings in strict mode" in planted.stderr + planted.stdout
    quiet = _build(config, tmp_path / "site", "--quiet")  # what hid the warnings from CI
    assert quiet.returncode == 2 and "would hide the warnings that --strict counts" in quiet.stderr
