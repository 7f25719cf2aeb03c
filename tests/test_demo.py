"""``make demo`` end to end on a small preset: a valid GIF and the comparison line."""

from __future__ import annotations

import re

from PIL import Image

from epizoo import demo


def test_demo_writes_a_gif_and_compares_del_flock_ideal(tmp_path):
    out = tmp_path / "demo.gif"
    line = demo.run("single_task", seed=1, out=out, every=3)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames > 2
    for name in ("del", "flock", "ideal"):
        assert re.search(rf"\b{name} (success|timeout) [0-9]+\.[0-9] s", line), line
