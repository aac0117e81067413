"""Imports every built-in estimator module so that each registers itself.

Add a new built-in by writing its module with ``@register("name")`` and
importing it here.
"""

from mrisim.estimators import hankel, kalman_cv, simple, static, ukf  # noqa: F401
