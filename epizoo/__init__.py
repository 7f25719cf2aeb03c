"""epizoo: multi-robot exploration, gossip and task completion with epistemic beliefs.

``import epizoo`` registers every id in :mod:`epizoo.registration` with
PettingZoo, so ``pettingzoo.make("parallel", "epizoo/gossip-v0")`` works.
"""

from epizoo.config import PRESETS, Scenario, make_scenario
from epizoo.registration import ENV_IDS, register_envs

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "PRESETS", "Scenario", "make_scenario", "__version__"]

register_envs()
