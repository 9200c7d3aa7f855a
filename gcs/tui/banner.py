"""The signing banner of the flight screen: one line that says whether the link is signed and verified, unsigned,
or has seen frames that failed the check, with the counts (``banner_text``: pure, from a ``LinkHealth`` snapshot).

It is redrawn by the status timer from the snapshot the link thread publishes (``ThreadedVehicle.link``): no
work in the render path beyond formatting a few integers, so it never costs the link a frame.

States (the widget's CSS class):

``-signed``    we have a key and nothing failed: ``SIGNED  key 1a2b3c4d  link id 17  verified 12,345``
``-bad``       we have a key and refused frames (dropped): the counts by reason and the last offender
``-unsigned``  no key: nothing is signed or checked; says so, and warns when the vehicle's frames are signed (it
               will refuse our unsigned commands)
"""

from __future__ import annotations

from typing import Any

from gcs.client import LinkHealth
from gcs.client.signing import SigningHealth
from gcs.tui.level_line import LevelLine
from link.signing_session import key_id

LEVELS = ("-signed", "-bad", "-unsigned")


def _n(v: int) -> str:
    return f"{v:,}"


def _reasons(counts: dict[str, int]) -> str:
    return ", ".join(f"{_n(n)} {r}" for r, n in counts.items() if n)


def banner_text(sg: SigningHealth) -> tuple[str, str]:
    """(the banner's text, its CSS class) for a link's signing snapshot."""
    vehicle = {r: n for r, n in sg.vehicle.items() if r != "ok"}
    refused_by_vehicle = f"  vehicle refused {_reasons(vehicle)}" if any(vehicle.values()) else ""
    if sg.active:
        ours = f"key {sg.key_id}  link id {sg.link_id}  verified {_n(sg.verified)}"
        if sg.rejected_total:
            last = f" (last: {sg.last_rejected})" if sg.last_rejected else ""
            return (f"BAD SIGNATURES SEEN  dropped {_reasons(sg.rejected)}{last}  {ours}{refused_by_vehicle}",
                    "-bad")
        return f"SIGNED  {ours}{refused_by_vehicle}", "-signed"
    if sg.signed_in:
        ids = ",".join(str(i) for i in sg.peer_link_ids)
        return (f"UNSIGNED link (no key): the vehicle signs (link id {ids}), so it refuses our commands; "
                f"--signing-key to fly it{refused_by_vehicle}", "-unsigned")
    return (f"UNSIGNED link: nothing signed, nothing verified (--signing-key to sign){refused_by_vehicle}",
            "-unsigned")


def waiting_text(key: bytes | None) -> tuple[str, str]:
    """The banner before the first snapshot (connecting)."""
    if key is None:
        return "UNSIGNED link: no key (--signing-key to sign)", "-unsigned"
    return f"SIGNING with key {key_id(key)}: waiting for the vehicle's signed frames", "-signed"


class SigningBanner(LevelLine):
    """One line above the status panel; :meth:`show` redraws it only when the text changed."""

    DEFAULT_CSS = """
    SigningBanner {
        height: 1;
        padding: 0 1;
        text-wrap: nowrap;
        text-overflow: ellipsis;
    }
    SigningBanner.-signed {
        background: $success 40%;
    }
    SigningBanner.-unsigned {
        background: $warning 40%;
    }
    SigningBanner.-bad {
        background: $error;
        color: $text;
        text-style: bold;
    }
    """

    LEVELS = LEVELS

    def __init__(self, key: bytes | None, **kwargs: Any) -> None:
        super().__init__(*waiting_text(key), **kwargs)

    def show(self, link: LinkHealth) -> None:
        self.set_line(*banner_text(link.signing))
