"""An installed package (a wheel, no checkout on the path) finds its configs as package data and
takes its data root from $MSQ_HSI_DATA."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

from msq_hsi.paths import CHECKOUT


def test_wheel_carries_the_configs_and_runs_from_elsewhere(tmp_path):
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                            "--no-build-isolation", "-q", "-w", str(wheels), str(CHECKOUT)],
                           capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert build.returncode == 0, build.stderr
    wheel = next(wheels.glob("msq_hsi-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "msq_hsi/configs/demo.yaml" in names and "msq_hsi/configs/scales/6.yaml" in names
    assert "msq_hsi/configs/hsi_generate.yaml" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)   # what pip install puts in site-packages
    data = tmp_path / "my data"
    data.mkdir()
    code = ("import msq_hsi.paths as p, msq.config as c, msq.scales as s, hsi.generate_cmd as h\n"
            "print(p.config_dir()); print(p.data_root())\n"
            "print(c.compose('hsi_generate', ['num=2'], h.GenerateSceneConfig).num)\n"
            "print(s.get_scale_preset('6').name)\n")
    # -I: isolated mode (no cwd, no user site); the venv's site-packages still give numpy etc.,
    # but the checkout's editable finder must not win over the extracted wheel: put it first
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["MSQ_HSI_DATA"] = str(data)
    proc = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(site)!r})"
                           f"\nexec({code!r})"], capture_output=True, text=True, cwd=tmp_path,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    assert lines[0] == str(site / "msq_hsi" / "configs")
    assert lines[1] == str(data)
    assert lines[2:4] == ["2", "6"]


def test_data_root_setting_wins_over_the_environment(monkeypatch, tmp_path):
    from msq_hsi.paths import data_root

    monkeypatch.setenv("MSQ_HSI_DATA", str(tmp_path / "env"))
    assert data_root() == tmp_path / "env"
    assert data_root(tmp_path / "given") == tmp_path / "given"
    monkeypatch.delenv("MSQ_HSI_DATA")
    assert data_root() == Path(CHECKOUT).parent / "shared" / "data"
