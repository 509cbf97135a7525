"""Skills (the given options) and the controller interface that skills and learned shortcuts share."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol

import numpy as np

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.structs import ObjectCentricState


class Controller(Protocol):
    """Acts in a single env, one action per step, until its caller sees the target abstract state."""

    label: str

    def reset(self, state: ObjectCentricState) -> None: ...

    def act(self, state: ObjectCentricState) -> np.ndarray:
        """One action of shape ``(action_dim,)`` for env 0 of ``state``."""
        ...


class Skill(ABC):
    """A hand-written closed-loop option for one lifted operator.

    ``reset(op, state)`` binds the skill to a ground operator in the current state; ``act(state)`` then
    returns one action per env step. The caller (edge simulation) decides success by checking that the
    operator's target abstract state has been reached, and failure after ``T_eval`` steps. Skills must be
    deterministic functions of (state, their own seeded draws) and bounded by iterations, never wall-clock.
    """

    operator_name: str

    @abstractmethod
    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None: ...

    @abstractmethod
    def act(self, state: ObjectCentricState) -> np.ndarray: ...


class SkillController:
    """A skill bound to one ground operator, seen through the :class:`Controller` interface."""

    def __init__(self, skill: Skill, operator: GroundOperator) -> None:
        if skill.operator_name != operator.name:
            raise ValueError(f"skill for {skill.operator_name} cannot run operator {operator}")
        self.skill = skill
        self.operator = operator
        self.label = str(operator)

    def reset(self, state: ObjectCentricState) -> None:
        self.skill.reset(self.operator, state)

    def act(self, state: ObjectCentricState) -> np.ndarray:
        return self.skill.act(state)
