"""A campaign on a cold numba cache says so once and compiles its kernel once before the tasks start."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers import _jit
from sim_vehicle.campaign import runner
from sim_vehicle.campaign.spec import CampaignSpec

numba = pytest.importorskip("numba")


def test_needs_compiling_is_true_on_a_cold_cache_and_false_once_compiled(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))  # read when a function is decorated

    def total(a: np.ndarray) -> float:
        return float(a.sum())

    f = _jit.njit(total)
    assert _jit.needs_compiling(f)
    assert f(np.ones(3)) == 3.0  # compiles and writes the cache
    assert not _jit.needs_compiling(f)
    assert any(tmp_path.rglob("*.nbi"))
    assert not _jit.needs_compiling(total)  # plain Python: nothing to compile
    assert not _jit.needs_compiling(numba.njit(cache=False)(total))  # uncached: nothing to share


@pytest.mark.parametrize("cold", [True, False])
def test_run_campaign_compiles_once_before_the_runs_only_on_a_cold_cache(
        cold: bool, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    events: list[str] = []
    monkeypatch.setattr(runner, "kernels_cold", lambda scenario: cold)
    monkeypatch.setattr(runner, "compile_kernels", lambda spec, params: events.append("compile"))
    real_chunk = runner.run_chunk
    monkeypatch.setattr(runner, "run_chunk", lambda *a: events.append("task") or real_chunk(*a))
    spec = CampaignSpec("exp1", ("astrl",), (0, 2), duration_s=0.5)
    result = runner.run_campaign(spec, None, progress=lambda done, total: events.append(f"progress {done}"))
    assert len(result.rows) == 2 and not result.interrupted
    err = capsys.readouterr().err
    if cold:
        assert err.count(runner.COMPILE_NOTICE) == 1
        assert events[:2] == ["compile", "progress 0"] and events.count("compile") == 1
    else:
        assert runner.COMPILE_NOTICE not in err and "compile" not in events
    assert "task" in events


def test_kernels_cold_names_each_scenarios_kernel() -> None:
    assert set(runner.KERNEL) == set(runner.FLY)  # every scenario's kernel is known
