"""The paper's offline reproduction: its scenarios as data, the simulation runner, ``reproduce`` and the figures."""
