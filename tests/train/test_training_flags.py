"""Training flags are checked before anything runs, all at once (issue 15, train/mappo.py)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_flags_test",
                                                  ROOT / "train" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def mappo():
    return _load("mappo")


@pytest.mark.parametrize(("flags", "message"), [
    (["--workers", "0"], "--workers 0; allowed"), (["--workers", "-1"], "--workers -1"),
    (["--frames-per-batch", "0"], "--frames-per-batch 0"), (["--epochs", "0"], "--epochs 0"),
    (["--minibatch-size", "0"], "--minibatch-size 0"),
    (["--total-frames", "0"], "--total-frames 0"),
    (["--gamma", "2"], "--gamma 2.0; allowed: a finite value with 0 < value <= 1"),
    (["--hidden", "0"], "--hidden 0"), (["--layers", "-1"], "--layers -1"),
    (["--eval-episodes", "-3"], "--eval-episodes -3"),
    (["--checkpoint-every", "-1"], "--checkpoint-every -1"),
    (["--baselines", "del", "gredy"], "--baselines ['gredy']: unknown; allowed: ["),
    (["--scenario", "nowhere"], "--scenario 'nowhere'"),
    (["--override", "n_robots=0"], "n_robots=0"),
    (["--macro-max-time", "0"], "--macro-max-time 0.0"),
    (["--num-envs", "0"], "--num-envs 0; allowed"),
    (["--num-envs", "3"], "--frames-per-batch 100 is not a multiple of --workers 1 x "
                          "--num-envs 3"),
    (["--num-envs", "2", "--env", "converge-v0"], "--num-envs 2 with --env"),
])
def test_a_bad_flag_is_an_argparse_error_naming_it(mappo, capsys, flags, message):
    with pytest.raises(SystemExit) as info:
        mappo.parse_args(["--preset", "smoke", *flags])
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_cuda_without_cuda_is_refused_up_front(mappo, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # as on a CPU-only box
    with pytest.raises(SystemExit):
        mappo.parse_args(["--device", "cuda"])
    assert "CUDA is not available" in capsys.readouterr().err


def test_all_bad_flags_are_reported_together(mappo, capsys):
    with pytest.raises(SystemExit):
        mappo.parse_args(["--epochs", "0", "--hidden", "0", "--gamma", "-1"])
    err = capsys.readouterr().err
    assert all(f in err for f in ("--epochs 0", "--hidden 0", "--gamma -1.0"))


def test_help_shows_the_defaults(mappo, capsys):
    with pytest.raises(SystemExit):
        mappo.parse_args(["--help"])
    out = capsys.readouterr().out
    assert "(default: 60000" in out and "(default: 0.99" in out and "default: laptop" in out


def test_help_shows_a_docstring_over_several_lines_whole(mappo):
    doc = mappo._field_docs()["arch"]  # two source lines under the field
    assert doc.startswith("Actor network") and doc.endswith("the critic is an MLP either way.")
    assert '"""' not in doc
    assert "  " not in doc  # the lines are joined by single spaces


def test_both_trainers_take_scenario_and_out_dir():
    sb3 = _load("sb3_ppo")
    a = sb3.parse_args(["--scenario", "hetero", "--out-dir", "x"])
    assert (a.preset, a.out) == ("hetero", Path("x"))
    b = sb3.parse_args(["--preset", "hetero", "--out", "y"])  # the older names still work
    assert (b.preset, b.out) == ("hetero", Path("y"))


def test_the_progress_line_says_its_success_is_the_sampled_policys(mappo):
    stats = {"episodes": 4, "return": 3.3, "mission_time": 43.8, "success": 1.0}
    line = mappo.progress_line(1, 3, 100, 3.0, 40.0, stats, 1.2, 0.6)
    assert "sampled success 1.00 (4 ended)" in line
