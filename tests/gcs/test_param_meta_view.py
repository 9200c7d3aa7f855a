"""gcs.tui.param_meta_view: the params screen's cells, default marking, details line and checks (pure)."""

from __future__ import annotations

import pytest

from gcs.tui import param_meta_view as pmv
from link.component_metadata import ParamMeta
from link.dialect import mav

F, INT = mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_INT32
LAW = ParamMeta("CTL_LAW", "Int32", "Control law", default=2, min=0, max=3,
                values=((0, "CSMC"), (1, "TSTA"), (2, "ASTRL"), (3, "PID")))
DN = ParamMeta("MPC_Z_VEL_MAX_DN", "Float", "Descent speed", units="m/s", default=0.7, min=0.1, max=5.0,
               decimal_places=1, long_desc="Line one.\nLine  two.")


def test_cells() -> None:
    assert pmv.value_text(3, INT, LAW) == "3 PID" and pmv.default_text(INT, LAW) == "2 ASTRL"
    assert pmv.range_text(LAW) == "4 values" and pmv.range_text(DN) == "0.1..5" and pmv.range_text(None) == ""
    assert pmv.number_text(1.25, F, DN) == "1.25" and pmv.number_text(1.5, F, DN) == "1.5"
    assert pmv.number_text(0.0004, F, DN) == "0.0004"  # one decimal place would show 0.0: the value wins
    assert pmv.number_text(12.0, F, DN) == "12.0"


def test_default_marking_in_float32() -> None:
    wire_07 = 0.699999988079071  # 0.7 as the float32 a PARAM_VALUE carries
    assert not pmv.differs(wire_07, F, DN) and pmv.differs(0.8, F, DN)
    assert pmv.differs(3, INT, LAW) and not pmv.differs(2, INT, LAW)
    assert not pmv.differs(5, F, None) and not pmv.differs(5, F, ParamMeta("X"))  # no default: no mark


def test_details_line() -> None:
    text = pmv.details("MPC_Z_VEL_MAX_DN", DN)
    assert text == ("MPC_Z_VEL_MAX_DN: Descent speed; unit m/s; range 0.1..5; default 0.7 — Line one. Line two.")
    assert "values 0 CSMC, 1 TSTA, 2 ASTRL, 3 PID" in pmv.details("CTL_LAW", LAW)
    assert pmv.details("X", None, "component 1 does not serve COMPONENT_METADATA") == (
        "X: no metadata (component 1 does not serve COMPONENT_METADATA)")


def test_parse_before_sending() -> None:
    assert pmv.parse_value("astrl", INT, LAW) == 2 and pmv.parse_value("1", INT, LAW) == 1
    assert pmv.parse_value("2", F, DN) == 2.0
    for text, meta, ptype, words in (("9", LAW, INT, "above its maximum 3"), ("6", DN, F, "above its maximum 5"),
                                     ("0", DN, F, "below its minimum 0.1"), ("x", DN, F, "not a number"),
                                     ("1.5", None, INT, "whole number"), ("inf", None, F, "value")):
        with pytest.raises(ValueError, match=words):
            pmv.parse_value(text, ptype, meta, "P")
