"""The example scripts run and produce what they promise."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "python" / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("link", [4, 6])
def test_plot_contact_saves_a_png(tmp_path, link):
    if not os.environ.get("CI"):
        pytest.importorskip("matplotlib")
    out = tmp_path / f"contact_{link}.png"
    assert load("plot_contact").main([str(out), "--link", str(link), "--seed", "2"]) == str(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
