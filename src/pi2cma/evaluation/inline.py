"""In-process evaluation: one vectorised ``task.rollout`` call per request (the default)."""

from __future__ import annotations

from collections.abc import Sequence

from ..tasks.base import RolloutResult, Task
from .base import Evaluator, Request, call_rollout


class InlineEvaluator(Evaluator):
    """Calls ``task.rollout`` on the whole (..., K, M, B) batch in this process."""

    kind = "inline"

    def evaluate_many(self, task: Task, requests: Sequence[Request]) -> list[RolloutResult]:
        return [call_rollout(task, r.samples, r.context, r.seeds) for r in requests]
