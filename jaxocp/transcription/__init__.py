"""The LGL transcription of a minimum-time problem into an NLP, in four parts:

* :mod:`~jaxocp.transcription.layout`: the variables z (layout, scales, bounds) and the traced :class:`Task`;
* :mod:`~jaxocp.transcription.sparsity`: which derivative entries can be nonzero (probed once per model);
* :mod:`~jaxocp.transcription.nlp`: the objective, the defects and their exact structured derivatives;
* :mod:`~jaxocp.transcription.paths`: inequality rows on the collocation polynomial (jerk and rate limits, the
  polynomial bounds of a multi-segment mesh) and their dense check;
* :mod:`~jaxocp.transcription.dense`: dense forms of the Jacobian for dense KKT solvers.

:func:`build` makes the :class:`Transcription` of a problem.
"""

from jaxocp.transcription.layout import Layout, Task, host_task, task_of, tasks_of
from jaxocp.transcription.nlp import Derivatives, JacobianBlocks, Transcription, build

__all__ = [
    "Derivatives",
    "JacobianBlocks",
    "Layout",
    "Task",
    "Transcription",
    "build",
    "host_task",
    "task_of",
    "tasks_of",
]
