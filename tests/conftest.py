"""Test-wide settings and the two lanes (markers registered in pyproject.toml).

Hypothesis: no per-example deadline (the first example of a test may pay for a numba compilation,
and tests never assert wall-clock times) and derandomized, so every CI run draws the same examples.

Markers, set here at collection by what a test uses, so that no test has to remember them:

- ``process``: the test starts a process or opens an IP socket. Found by reading the source of the
  test, of the fixtures it requests (transitively) and of the functions of the tests package it calls
  (a few levels deep) for the names in ``PROCESS_USES``. A test that does either without being found
  fails (the guard below), so the fast lane cannot quietly grow a process test.
- ``slow``: in-memory but long (seconds of CPU each on an idle machine): the files and tests in ``SLOW``.

``make test-fast`` runs ``-m "not process and not slow"``; ``make test`` runs everything.
"""

from __future__ import annotations

import inspect
import re
import socket
import subprocess
import types
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from hypothesis import settings

settings.register_profile("project", deadline=None, derandomize=True, max_examples=100)
settings.load_profile("project")

#: What starts a process or opens a socket, as it appears in the source of a test, a fixture or a helper.
PROCESS_USES = re.compile(
    r"\b(subprocess|Popen|create_subprocess_exec|socket\.socket|socket\.create_server|socket\.create_connection"
    r"|free_port|vehicle_process|start_vehicle|SimProcess|Vehicle\.connect|open_transport|ThreadedVehicle|BIN)\b"
    r"|\bsim=True")  # GcsApp(sim=True) starts sim-vehicle

#: In-memory tests too long for the fast lane: a file (every test in it) or a file::test name (all its
#: parameters). Each took 3 s or more in a fast-lane run on this 2-core machine shared by six sessions
#: (about a second or more idle): together 230 of the lane's 290 s there.
SLOW: frozenset[str] = frozenset({
    # about 0.6 s or more each in the fast lane (2026-12-21, issue 17): make test-fast stays under a minute
    "tests/gcs/test_analyse_segments.py::test_a_segment_too_short_is_said_never_scored",
    "tests/gcs/test_analyse_segments.py::test_each_segment_scores_like_hover_score_on_its_own_samples",
    "tests/gcs/test_analyse_segments.py::test_json_keys_of_a_segment_and_the_comparison",
    "tests/gcs/test_analyse_segments.py::test_the_input_psd_finds_each_laws_tone_and_its_power",
    "tests/gcs/test_convert.py::test_tlog_to_mcap_layout_directions_clocks_and_schemas",
    "tests/gcs/test_convert_ulog.py::test_analyse_scores_the_converted_log_as_the_samples_say",
    "tests/gcs/test_convert_ulog.py::test_truncated_at_many_offsets_never_a_traceback",
    "tests/gcs/test_metadata.py::test_download_completes_under_loss_of_every_fourth_reply",
    "tests/gcs/test_plot.py::test_png",
    "tests/gcs/test_tui_any_vehicle.py::test_px4_like_vehicle_params_progress_modes_and_no_law_or_gust",
    "tests/gcs/test_tui_files.py::test_mission_screen_open_and_save_keys",
    "tests/gcs/test_tui_files.py::test_mission_screen_save_keeps_fence_and_rally",
    "tests/gcs/test_tui_params_keys.py::test_escape_leaves_the_search_box_before_the_screen",
    "tests/sim_vehicle/test_campaign.py::test_sweep_plots_are_written_and_grow_with_the_groups",
    "tests/sim_vehicle/test_campaign_compile.py::test_needs_compiling_is_true_on_a_cold_cache_and_false_once_compiled",
    "tests/sim_vehicle/test_hil_sensors.py::test_gps_error_is_slow_with_the_stated_sigma",
    "tests/sim_vehicle/test_hil_sensors.py::test_gps_passes_px4s_drift_check_where_white_noise_fails",
    "tests/sim_vehicle/test_hil_sensors.py::test_gps_velocity_carries_the_error_rate",
    "tests/sim_vehicle/test_paper_figures.py::test_sigma_axis_follows_the_gains_units",
    "tests/sim_vehicle/test_remote_plant.py::test_iris_airframe_flies_the_iris_bridge",
    "tests/sim_vehicle/test_sim1_models.py::test_every_variant_runs_and_gives_every_field",
    "tests/sim_vehicle/test_tune.py::test_same_arguments_give_the_same_bytes",
    "tests/sim_vehicle/test_vehicle_commands.py::test_law_switch_in_flight_is_bumpless",
    "tests/sim_vehicle/test_vehicle_geofence.py::test_flying_out_of_an_inclusion_circle_announces_once_and_takes_gf_action",
    "tests/test_import_contract.py::test_every_package_keeps_its_import_contract",
    "tests/test_import_contract.py::test_known_violations_are_still_there",

    "tests/controllers/test_reaching_time.py::test_r1_closed_form_matches_quadrature",
    "tests/fuzz/test_peer_cap.py::test_spoofed_sources_stay_within_the_cap_and_the_vehicle_stays_tracked",
    "tests/gcs/test_analyse.py::test_a_clock_restart_mid_file_scores_the_part_after_it",
    "tests/gcs/test_analyse_segments.py::test_the_new_figures_are_written_only_with_ctl",  # seven PNGs
    "tests/gcs/test_analyse.py::test_controller_chatter_and_slopes",
    "tests/gcs/test_analyse.py::test_read_recording_reports_recovery",
    "tests/gcs/test_analyse.py::test_sinusoid_rms_mean_and_band",
    "tests/gcs/test_analyse.py::test_step_settles_at_the_step",
    "tests/gcs/test_analyse.py::test_tracking_cross_track_per_leg",
    "tests/gcs/test_bad_files.py::test_analyse_bad_content",
    "tests/gcs/test_bad_files.py::test_analyse_truncated_at_many_offsets",
    "tests/gcs/test_bad_files.py::test_convert_truncated_at_many_offsets",
    "tests/gcs/test_experiment.py::test_scoring_warns_of_a_lossy_link",
    "tests/gcs/test_recorder.py::test_generated_schema_content",
    "tests/gcs/test_recorder_memory.py::test_fast_writer_writes_the_same_bytes_as_mcaps_writer",
    "tests/gcs/test_recorder_memory.py::test_memory_stays_flat_over_thousands_of_chunks",
    "tests/gcs/test_tui_inspector.py::test_inspector_screen_lists_picks_and_plots_at_80x24",  # a pilot, 3-9 s
    "tests/gcs/test_tui_snapshots.py",  # Textual renders each screen to SVG and compares
    "tests/link/test_codec.py::test_fuzzed_datagrams_never_hide_a_valid_frame_appended_to_them",
    "tests/link/test_heartbeat.py::test_in_order_loss_equals_the_numbers_skipped",
    "tests/sim_vehicle/test_hil_estimator.py::test_estimated_vertical_velocity_has_no_steady_offset_in_a_hover",
    "tests/sim_vehicle/test_hil_estimator.py::test_hover_cost_of_the_estimator_against_ground_truth",
    "tests/sim_vehicle/test_pacing.py::test_battery_drains_armed_as_sim_bat_drain_and_refills_disarmed_so_arming_never_runs_out",
    "tests/sim_vehicle/test_paper_figures.py::test_every_figure_file_is_written",  # 3-7 s each: Agg drawing
    "tests/sim_vehicle/test_sim1_models.py::test_plot_with_models_writes_one_directory_per_model_and_none_for_a_diverged_one",
    "tests/sim_vehicle/test_report.py::test_all_writes_every_section_and_every_figure_it_links",  # 11 figures
    "tests/sim_vehicle/test_report.py::test_one_scenario_writes_its_part_and_the_same_json",  # 6 figures
})

_HELPER_DEPTH = 3  # how far calls are followed through the tests package's own functions


def _source(obj: object) -> str:
    try:
        return inspect.getsource(obj)  # type: ignore[arg-type]
    except (OSError, TypeError):
        return ""


def _uses_process(func: Callable[..., Any], seen: set[int], depth: int) -> bool:
    """Whether ``func`` or a function of the tests package it names (``depth`` levels) uses PROCESS_USES."""
    if id(func) in seen:
        return False
    seen.add(id(func))
    if PROCESS_USES.search(_source(func)):
        return True
    code = getattr(func, "__code__", None)
    if code is None or depth == 0:
        return False
    glob = getattr(func, "__globals__", {})
    names = set(code.co_names)
    for const in code.co_consts:  # nested functions and lambdas
        if isinstance(const, types.CodeType):
            names.update(const.co_names)
    for name in names:
        target = glob.get(name)
        if isinstance(target, type):
            target = getattr(target, "__init__", None)
        if isinstance(target, types.FunctionType) and target.__module__.startswith("tests."):
            if _uses_process(target, seen, depth - 1):
                return True
    return False


def _is_process(item: pytest.Function) -> bool:
    seen: set[int] = set()
    if _uses_process(item.function, seen, _HELPER_DEPTH):
        return True
    for defs in item._fixtureinfo.name2fixturedefs.values():
        for fixture in defs:
            func = fixture.func
            if func.__module__.startswith("tests.") and func.__module__ != __name__ \
                    and _uses_process(func, seen, _HELPER_DEPTH):
                return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if not isinstance(item, pytest.Function):
            continue
        path = item.nodeid.split("::", 1)[0]
        for key in (path, f"{path}::{item.originalname}"):
            if key in SLOW:
                item.add_marker(pytest.mark.slow)
        if _is_process(item):
            item.add_marker(pytest.mark.process)


def _refuse(what: str) -> Callable[..., Any]:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError(f"this test {what} but is not marked 'process': name what it uses in "
                             "tests/conftest.py::PROCESS_USES (or mark it @pytest.mark.process)")
    return refuse


@pytest.fixture(autouse=True)
def _process_guard(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """In a test not marked ``process``: starting a process or using an IP socket fails the test."""
    if request.node.get_closest_marker("process") is not None:
        yield
        return
    monkeypatch.setattr(subprocess.Popen, "__init__", _refuse("starts a process"))
    for method in ("bind", "connect", "connect_ex", "sendto"):
        original = getattr(socket.socket, method)

        def guarded(self: socket.socket, *args: Any, _original: Any = original, **kwargs: Any) -> Any:
            if self.family in (socket.AF_INET, socket.AF_INET6):
                _refuse("opens an IP socket")()
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(socket.socket, method, guarded)
    yield


@pytest.fixture(autouse=True, scope="session")
def _private_state_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Every process the tests start keeps its signing state (``$XDG_STATE_HOME/astrl-flight``) in a directory of
    this run's own: a SETUP_SIGNING in one test must not make a later vehicle, or the user's, start signing."""
    import os

    old = os.environ.get("XDG_STATE_HOME")
    os.environ["XDG_STATE_HOME"] = str(tmp_path_factory.mktemp("xdg-state"))
    yield
    if old is None:
        os.environ.pop("XDG_STATE_HOME", None)
    else:
        os.environ["XDG_STATE_HOME"] = old
