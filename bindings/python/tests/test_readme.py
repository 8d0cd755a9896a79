"""The README's Python example runs as written (from the repository root) and says what it
prints."""

import os
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[3]


def test_readme_python_block_runs(capsys):
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, "the Python section has an example"
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        scope = {}
        exec(compile(blocks[0], "README.md", "exec"), scope)
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == ["150", "200", "250"]
    assert abs(float(out[2].split()[1]) - (-0.0019749)) < 5e-8
    assert abs(scope["pf"].buses.loc["Bb-B1", "v_pu"] - 1.0006926) < 6e-8
    assert len(scope["year"]) == 8760 and scope["year"]["converged"].all()
