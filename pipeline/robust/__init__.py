"""The robust, trigger-anchored correction (``mode = "robust"``); see :mod:`.method`.

``pipeline.params`` imports :class:`RobustParams` from here, so this package's modules
import ``pipeline.params`` only for type checking.
"""

from __future__ import annotations

from pipeline.robust.method import correct_robust
from pipeline.robust.params import RobustParams

__all__ = ["RobustParams", "correct_robust"]
