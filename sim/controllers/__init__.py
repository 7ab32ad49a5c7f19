"""Hand-written controllers for ``sim.drive`` (callables from observation to action)."""

from .centerline import CenterlineDriver
from .plan_servo import PlanServo
from .plan_tracker import PlanTracker

__all__ = ["CenterlineDriver", "PlanServo", "PlanTracker"]
