"""What the README quotes equals what the commands compute (tools/readme_numbers.py); timings excepted."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _tool():
    spec = importlib.util.spec_from_file_location("readme_numbers", ROOT / "tools" / "readme_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_numbers_are_the_commands_numbers():
    tool = _tool()
    text = "\n".join(page.read_text() for page in tool.PAGES)  # the README and the documentation pages
    quoted_values, quoted_blocks = tool.marked(text)
    values, blocks = tool.compute(workers=2)
    assert set(quoted_values) == set(values) and set(quoted_blocks) == set(blocks)
    stale = {k: (quoted_values[k], v) for k, v in values.items() if quoted_values[k] != v}
    assert not stale, f"README quotes other values than the commands give (README, computed): {stale}; run tools/readme_numbers.py --write"
    for k, b in blocks.items():
        assert quoted_blocks[k] == b, f"README table '{k}' differs from the commands' output; run tools/readme_numbers.py --write"


def test_the_budget_command_and_the_readme_give_a_change_the_same_sign():
    # FFPD s1 without the I_arm error: 0.178 -> 0.0960 mm is a change of -46.1 %, printed as such by
    # `t3kr budget` and as "−46 %" in the README's table (it printed +46.2 % as a "share removed")
    from t3kr_pin.experiments.report import budget_text

    tool = _tool()
    rows = []
    for effect in tool._EFFECTS:
        for s in ("scenario1", "scenario2"):
            for c in ("rise", "ffpd", "erise+"):
                off = effect == "no I_arm error" and c == "ffpd"
                rmse = 0.0960 if off else 0.178
                rows.append({"scenario": s, "effect": effect, "controller": c, "failed": False, "failure": "",
                             "rmse_x_mm": rmse, "rmse_q_deg": 0.0, "change_x_pct": 100 * (rmse - 0.178) / 0.178})
    line = next(ln for ln in budget_text(rows).splitlines() if ln.startswith("no I_arm error"))
    assert "0.0960 ( -46.1 %)" in line and "+" not in line.split("0.0960")[1].split(")")[0]
    row = next(ln for ln in tool._budget(rows).splitlines() if ln.startswith("| 25 % I_arm error"))
    assert "0.0960 (−46 %)" in row


def test_the_readme_first_example_runs_and_tracks():
    """The README's first example, run as a user pastes it: the compiled loop, a sub-millimetre RMSE_x."""
    import contextlib
    import io
    import re

    text = (ROOT / "README.md").read_text()
    code = re.search(r"## A first example\n\n```python\n(.*?)```", text, re.S).group(1)
    scope = {}
    with contextlib.redirect_stdout(io.StringIO()) as out:
        exec(compile(code, "README.md", "exec"), scope)
    rmse, loop = out.getvalue().split()
    assert loop == "compiled" and 0.0 < float(rmse) < 1.0
    assert scope["result"].metrics().rmse_x_mm == float(rmse)
