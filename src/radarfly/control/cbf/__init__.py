"""The CBF safety filter: the desired acceleration made safe against radars, terrain and limits.

=====================  ================================================================================
:mod:`.filter`         :class:`SafetyFilter`: the barriers' rows at a state and the QP over them
:mod:`.barriers`       the barrier functions (radar zones, terrain floor, acceleration limits)
:mod:`.threats`        radars that appear or move, as the filter sees them
:mod:`.qp`             the small QP the filter solves
:mod:`.config`         the ``[controller.cbf]`` settings and their rules
=====================  ================================================================================
"""

from radarfly.control.cbf.filter import SafetyFilter

__all__ = ["SafetyFilter"]
