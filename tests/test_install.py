"""The installed (non-editable) package finds its models, outside the source tree."""

import os
import subprocess
import sys

import pytest

from conftest import REPO

CHECK = """
import sys, pathlib
import fall_diagram, fall_diagram.robot as r
from fall_diagram.scenario import load_scenario
from fall_diagram.diagram import MakeFallDiagram
xml = r.models_package_xml()
assert str(xml).startswith(sys.argv[1]), (xml, sys.argv[1])
s = load_scenario(data="s: {duration: 0.01, recording: {enabled: false}}")
fall = MakeFallDiagram(s)
print("OK", xml, fall.robot.nu, round(fall.robot.mass, 3))
"""


def test_non_editable_install_finds_models(tmp_path):
    target = tmp_path / "site"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(REPO)],
        capture_output=True, text=True, timeout=300,
    )
    if build.returncode != 0 and "No module named" in build.stderr:
        pytest.skip(f"cannot build a wheel here: {build.stderr.strip()[-200:]}")
    assert build.returncode == 0, build.stderr
    assert (target / "fall_diagram" / "models" / "hrp4" / "hrp4.urdf").is_file()
    env = dict(os.environ, PYTHONPATH=str(target))
    proc = subprocess.run(
        [sys.executable, "-c", CHECK, str(target)], capture_output=True, text=True,
        cwd=tmp_path, env=env, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("OK") and " 30 " in proc.stdout
