"""The package as a user gets it: no import cycles, ``python -m cablesort``, one version, and a
wheel install that finds the shipped checkpoints."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import cablesort

SRC = Path(cablesort.__file__).parent


def _import_graph() -> dict[str, set[str]]:
    """Module -> the cablesort modules it imports (anywhere in it, function bodies too)."""
    mods = {}
    for f in SRC.rglob("*.py"):
        parts = ("cablesort", *f.relative_to(SRC).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = f
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cablesort"):
                base = node.module
                graph[m] |= {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods}
                graph[m] |= {base} if base in mods else set()
            elif isinstance(node, ast.Import):
                graph[m] |= {a.name for a in node.names if a.name in mods}
        graph[m].discard(m)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                return stack[stack.index(t) :] + [t]
            if t not in state and (c := visit(t)):
                return c
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_no_import_cycles():
    g = _import_graph()
    assert _cycle(g) is None, " -> ".join(_cycle(g) or [])
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]  # it finds one


def test_python_dash_m_and_one_version():
    from importlib.metadata import version

    r = subprocess.run(
        [sys.executable, "-m", "cablesort", "--version"], capture_output=True, text=True
    )
    assert r.returncode == 0 and r.stdout.strip() == f"cablesort {cablesort.__version__}"
    assert version("cablesort") == cablesort.__version__  # pyproject reads __version__


@pytest.mark.slow
def test_wheel_install_finds_the_shipped_checkpoints(tmp_path, samples):
    """Build the wheel, install it into a fresh venv (dependencies borrowed from this one, without
    its editable cablesort) and segment a rendered image with the shipped fastseg."""
    repo = Path(__file__).parents[1]
    src = tmp_path / "repo"
    shutil.copytree(repo / "src", src / "src", ignore=shutil.ignore_patterns("*.egg-info"))
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(repo / f, src / f)
    pip = [sys.executable, "-m", "pip", "-q"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(src)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("cablesort-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # a plain path entry: the .pth files there (this venv's editable cablesort) are not run
    (Path(site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([*pip, "--python", str(py), "install", "--no-deps", str(wheel)], check=True)
    import cv2

    img = tmp_path / "img" / "3.png"
    img.parent.mkdir()
    cv2.imwrite(str(img), samples[3].rgb[..., ::-1])
    where = subprocess.run(
        [str(py), "-c", "import cablesort.models as m; print(m.shipped_checkpoint('fastseg'))"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    ).stdout.strip()
    assert where.startswith(site) and Path(where).is_file()  # inside the installed wheel
    r = subprocess.run(
        [str(venv / "bin" / "cablesort"), "segment", str(img), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    import json

    assert len(json.loads((tmp_path / "o" / "3.json").read_text())["instances"]) >= 2


def test_resample_polyline_keeps_ends_and_never_exceeds_the_spacing():
    import numpy as np

    from cablesort.geometry import arc_length, label_image, resample_polyline

    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])  # 15 long
    r = resample_polyline(line, 4.0)
    assert len(r) == 5 and np.allclose(r[0], line[0]) and np.allclose(r[-1], line[-1])
    assert np.allclose(r[:, 0], [0, 3.75, 7.5, 10, 10])  # ceil(15 / 4) = 4 steps of 3.75
    assert np.allclose(r[:, 1], [0, 0, 0, 1.25, 5])  # along the polyline, round the corner
    assert len(resample_polyline(line, 5.0)) == 4  # exactly 3 steps of 5
    world = np.c_[line, 2 * line]  # resampled by the arc length of the first two columns
    rw = resample_polyline(world, 4.0, arc=arc_length(line))
    assert np.allclose(rw[:, 2:], 2 * rw[:, :2])
    assert len(resample_polyline(line[:1], 1.0)) == 1
    masks = [np.eye(3, dtype=bool), np.ones((3, 3), bool)]
    lab = label_image(masks, (3, 3))
    assert (lab[np.eye(3, dtype=bool)] == 0).all() and (lab[~np.eye(3, dtype=bool)] == 1).all()
    assert (label_image([], (2, 2)) == -1).all()


def test_cli_reference_is_the_parsers_help():
    from cablesort.cli import build_parser
    from cablesort.cli.reference import _walk, markdown

    doc = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    if sys.version_info[:2] == (3, 11):  # the version it is generated with: argparse's layout
        assert doc == markdown(), "regenerate: python -m cablesort.cli.reference > docs/cli.md"
    for name, p in _walk(build_parser(), "cablesort"):  # any version: every command and flag
        assert f"## `{name}`" in doc
        for action in p._actions:
            for opt in action.option_strings:
                assert opt in doc, (name, opt)


def test_commands_in_the_docs_parse():
    """Every ``cablesort ...`` line in a bash block of the READMEs and docs/ is a valid command."""
    import re
    import shlex

    from cablesort.cli import build_parser

    root = Path(__file__).parents[1]
    n = 0
    docs = [root / "README.md", root / "results" / "README.md"]
    docs += [root / "src" / "cablesort" / "models" / "README.md", *(root / "docs").glob("*.md")]
    for md in docs:
        for block in re.findall(r"```bash\n(.*?)```", md.read_text(), re.S):
            text = block.replace("\\\n", " ")
            for line in text.splitlines():
                for cmd in line.split("&&"):
                    cmd = cmd.split("#")[0].strip()
                    cmd = re.sub(r"^\S*/bin/cablesort ", "cablesort ", cmd)  # a venv's
                    if not cmd.startswith("cablesort ") or "$(" in cmd:
                        continue
                    build_parser().parse_args(shlex.split(cmd)[1:])  # SystemExit if not
                    n += 1
    assert n >= 20
