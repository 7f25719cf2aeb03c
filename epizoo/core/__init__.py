"""Pure simulation (numpy only): maps, robots, sensing, communication, tasks, planning."""

from epizoo.core.world import World, build_world

__all__ = ["World", "build_world"]
