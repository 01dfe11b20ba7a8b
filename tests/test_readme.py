"""What the README quotes equals what the commands compute (tools/readme_numbers.py); timings excepted."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("readme_numbers", ROOT / "tools" / "readme_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_numbers_are_the_commands_numbers():
    tool = _tool()
    text = (ROOT / "README.md").read_text()
    quoted_values, quoted_blocks = tool.marked(text)
    values, blocks = tool.compute(workers=2)
    assert set(quoted_values) == set(values) and set(quoted_blocks) == set(blocks)
    stale = {k: (quoted_values[k], v) for k, v in values.items() if quoted_values[k] != v}
    assert not stale, f"README quotes other values than the commands give (README, computed): {stale}; run tools/readme_numbers.py --write"
    for k, b in blocks.items():
        assert quoted_blocks[k] == b, f"README table '{k}' differs from the commands' output; run tools/readme_numbers.py --write"
