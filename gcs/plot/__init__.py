"""``gcs plot``: any recorded field against time, with the vehicle's modes and the ground station's events.

:mod:`gcs.plot.series` (names, reading, extraction), :mod:`gcs.plot.render` (terminal and PNG),
:mod:`gcs.plot.cli` (the subcommand).
"""
