"""The real robot on a Raspberry Pi: its TOML (``config``, the one strict loader), the
builders of its devices (``build``), the robot (``robot``) and its emulation on fake
devices with the simulator as the world (``emulated``).

May import errors, stopping, config, hardware, robots and sensing; only ``emulated``
imports robots.sim (and so MuJoCo): the Pi install never loads it.
"""
