"""Preset files: what every ``--preset NAME|FILE`` reads and what ``sim-vehicle tune`` writes (README "Preset
files").

A preset is a name of ``controllers.presets.PRESET_NAMES`` or the path of a JSON file::

    {"format": "astrl-preset/1", "name": "tuned-astrl", "airframe": "mambo", "tuned": {...free metadata...},
     "laws": {"csmc": {ControlParams.to_dict()}, "tsta": {...}, "astrl": {...}, "pid": {...}}}

(also read: the older ``{"laws": {law: gains}}`` and ``{law: gains}``). The gains are in the Mambo's frame, as
the named presets; another airframe rescales them (``sim_vehicle.autopilot.params.scale_to_airframe``). A law
the file does not hold keeps the ``default`` gains. A name is always a name: a file called ``default`` is given
as ``./default``. The checks of the document itself are pure and live in ``controllers.presets``; this module
reads and writes the files and turns every failure into one :class:`PresetError` line.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from controllers.errors import ControllerError
from controllers.params import LAW_NAMES, ControlParams
from controllers.presets import PRESET_AIRFRAME, PRESET_FORMAT, PRESET_NAMES, params_from_dict, preset, tunings_from_doc
from sim_vehicle.errors import SimVehicleError

__all__ = ["PRESET_FORMAT", "PRESET_NAMES", "PresetError", "load_preset", "load_tunings", "params_from_dict",
           "preset_arg", "read_preset_meta", "write_preset"]


class PresetError(SimVehicleError):
    """A preset that is neither a known name nor a readable, valid preset file; the message is one line."""


def _read_doc(text: str) -> object:
    """The parsed JSON of the preset file ``text``; raises PresetError."""
    path = Path(text)
    try:
        if not text or not path.exists():
            raise PresetError(f"unknown preset {text!r}; choose from {', '.join(PRESET_NAMES)} or give a preset "
                              "JSON file")
        if not path.is_file():
            raise PresetError(f"preset file {text}: not a regular file")
        raw = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PresetError(f"preset file {text}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise PresetError(f"preset file {text}: not UTF-8 text (a preset file is JSON)") from None
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise PresetError(f"preset file {text}: not JSON ({exc})") from None
    except RecursionError:
        raise PresetError(f"preset file {text}: not JSON (nested too deeply)") from None


def load_tunings(name_or_file: str) -> dict[str, ControlParams]:
    """The gains of every law (csmc, tsta, astrl, pid) of a named preset or a preset file (Mambo frame).

    Raises :class:`PresetError`: an unknown name, a missing or unreadable file, not JSON, another format, an
    unknown law or gain field, gains out of range.
    """
    if name_or_file in PRESET_NAMES:
        return {law: preset(name_or_file, law) for law in LAW_NAMES}
    doc = _read_doc(name_or_file)
    report = _report_kind(doc)
    if report is not None:
        raise PresetError(f"preset file {name_or_file}: this is a sim-vehicle {report} report.json, not a preset "
                          "(give the preset.json that sim-vehicle tune writes beside it, or a preset name)")
    try:
        return tunings_from_doc(doc)
    except ControllerError as exc:
        raise PresetError(f"preset file {name_or_file}: {exc}") from None


def _report_kind(doc: object) -> str | None:
    """``campaign`` or ``tune`` when ``doc`` is one of those commands' report.json (a likely mistake: tune writes
    it beside preset.json), else None. Without this, the older ``{"laws": ...}`` and plain ``{law: gains}``
    formats read a report's keys as laws and gain fields and name a dozen unknown ones."""
    if not isinstance(doc, dict) or "format" in doc:
        return None
    if {"paired", "seeds", "laws"} <= doc.keys():
        return "campaign"
    if {"sampler", "trials", "train_seeds"} <= doc.keys():
        return "tune"
    return None


def read_preset_meta(name_or_file: str) -> dict[str, Any]:
    """A preset file's ``tuned`` metadata (what ``sim-vehicle tune`` wrote there); ``{}`` for a named preset or a
    file without it. Raises :class:`PresetError` for a file that is not a valid preset."""
    if name_or_file in PRESET_NAMES:
        return {}
    load_tunings(name_or_file)  # the file must be a valid preset
    doc = _read_doc(name_or_file)
    tuned = doc.get("tuned") if isinstance(doc, dict) else None
    return dict(tuned) if isinstance(tuned, dict) else {}


def load_preset(name_or_file: str, law: str) -> ControlParams:
    """``load_tunings(name_or_file)[law]``: the gains ``law`` flies. Raises :class:`PresetError`."""
    if law not in LAW_NAMES:
        raise PresetError(f"unknown law {law!r}; choose from {', '.join(LAW_NAMES)}")
    return load_tunings(name_or_file)[law]


def write_preset(path: str | os.PathLike[str], tunings: Mapping[str, ControlParams], *, name: str,
                 meta: Mapping[str, Any] | None = None) -> None:
    """Write a complete preset file (every law of ``LAW_NAMES``; Mambo-frame gains) that every ``--preset``
    reads back equal (``load_tunings(path) == tunings``). Deterministic bytes: fixed key order (format, name,
    airframe, tuned, laws in ``LAW_NAMES`` order, each law's fields in ``ControlParams.to_dict`` order), ``meta``
    (stored as ``tuned``) with sorted keys, no time stamp; written to a temporary file and renamed into place.

    Raises :class:`PresetError`: a law missing, ``meta`` not JSON (NaN included), the file not writable.
    """
    missing = [law for law in LAW_NAMES if law not in tunings]
    if missing:
        raise PresetError(f"a preset file holds every law; no gains for {', '.join(missing)}")
    try:
        tuned = json.loads(json.dumps(dict(meta or {}), sort_keys=True, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise PresetError(f"preset metadata is not plain JSON: {exc}") from None
    doc = {"format": PRESET_FORMAT, "name": str(name), "airframe": PRESET_AIRFRAME, "tuned": tuned,
           "laws": {law: replace(tunings[law], law=law).to_dict() for law in LAW_NAMES}}
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, target)
    except OSError as exc:
        raise PresetError(f"cannot write preset file {target}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)


def preset_arg(text: str) -> str:
    """An argparse type: a preset name, or a readable, valid preset file (checked now, so that a bad
    ``--preset`` is one line and exit 2 before anything runs). Returns ``text`` as given."""
    try:
        load_tunings(text)
    except PresetError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text
