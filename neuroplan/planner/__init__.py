"""The planner users call: :class:`Planner` (a trained TM in its scene, planning arrays) and the
verified hybrid planner's scene wiring (:mod:`neuroplan.planner.checker`).

A top-level package at the ``models`` layer (tests/unit/test_layering.py): it uses ``sim``,
``planning`` and ``models``; ``inference`` (``neuroplan plan``) and ``evaluation`` use it.
"""

from neuroplan.planner.api import UNVERIFIED, Plan, Planner, query_states

__all__ = ["UNVERIFIED", "Plan", "Planner", "query_states"]
