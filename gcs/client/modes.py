"""PX4 flight-mode names from HEARTBEAT ``custom_mode`` (main mode bits 16–23, sub mode 24–31)."""

from __future__ import annotations

from link.heartbeat import px4_custom_mode, px4_mode_from_custom

#: PX4 main modes (px4_custom_mode.h).
MAIN_MODES: dict[int, str] = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
                              7: "STABILIZED", 8: "RATTITUDE"}
#: PX4 AUTO sub modes.
AUTO_SUB_MODES: dict[int, str] = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                                  8: "FOLLOW_TARGET", 9: "PRECLAND"}


def px4_mode_name(custom_mode: int) -> str:
    """``"AUTO.LOITER"``, ``"OFFBOARD"``, ...; unknown modes as ``"MODE(main,sub)"``."""
    main, sub = px4_mode_from_custom(custom_mode)
    name = MAIN_MODES.get(main)
    if name is None:
        return f"MODE({main},{sub})"
    if main == 4:
        return f"AUTO.{AUTO_SUB_MODES.get(sub, str(sub))}"
    return name


def px4_mode_from_name(name: str) -> tuple[int, int]:
    """Inverse of :func:`px4_mode_name` for the named modes: ``(main, sub)``. Raises ValueError."""
    main_name, _, sub_name = name.upper().partition(".")
    mains = {v: k for k, v in MAIN_MODES.items()}
    if main_name not in mains:
        raise ValueError(f"unknown PX4 mode {name!r}")
    main = mains[main_name]
    if main == 4:
        subs = {v: k for k, v in AUTO_SUB_MODES.items()}
        if sub_name not in subs:
            raise ValueError(f"unknown PX4 AUTO sub mode {name!r}")
        return main, subs[sub_name]
    return main, 0


__all__ = ["AUTO_SUB_MODES", "MAIN_MODES", "px4_custom_mode", "px4_mode_from_name", "px4_mode_name"]
