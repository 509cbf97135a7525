"""Running the given skills as macro-actions, shared by HRL, HRL-masked and SOL.

A grounded skill (one of ``system.ground_operators``) called in a state whose atoms satisfy its
preconditions runs closed-loop until the perceived abstract state equals the operator's target
(``op.apply(atoms)``, the same exact test as the planner's edges), the task is solved, ``cap`` steps pass,
or the episode runs out of steps. A skill whose preconditions do not hold is a no-op: one env step of
the hold action (:func:`~slap_bench.baselines.common.hold_action`), so every decision costs at least one
real, recorded env step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import ObjectCentricState
from slap_bench.abstractions.system import System
from slap_bench.baselines.common import hold_action

# step(env_action, label) -> (state after the step, task solved, episode out of steps)
StepFn = Callable[[np.ndarray, str], tuple[ObjectCentricState, bool, bool]]


@dataclass
class SkillOutcome:
    state: ObjectCentricState
    steps: int
    feasible: bool
    reached: bool  # the operator's target abstract state was reached
    success: bool  # the task was solved
    out_of_time: bool


def noop_label(op: GroundOperator) -> str:
    return f"noop[{op}]"


def feasible_mask(system: System, atoms: frozenset) -> np.ndarray:
    """``(n_ops,)`` bool: which ground operators' preconditions hold in ``atoms``."""
    return np.array([op.applicable(atoms) for op in system.ground_operators], dtype=bool)


def static_predicates(system: System) -> frozenset[str]:
    """Predicates that no grounded operator adds or deletes: their atoms are the same in every state."""
    changed = {a.predicate for op in system.ground_operators for a in (*op.add_effects, *op.delete_effects)}
    return frozenset({a.predicate for op in system.ground_operators for a in op.preconditions} - changed)


def statically_possible(system: System, atoms: frozenset) -> tuple[GroundOperator, ...]:
    """The grounded skills whose static preconditions hold in ``atoms`` (any state of the task): the others
    can never run (a Reach of the table, a Grasp of a blocker as if it were the target block). Order is kept."""
    static = static_predicates(system)
    return tuple(op for op in system.ground_operators
                 if all(a in atoms for a in op.preconditions if a.predicate in static))


def run_skill(system: System, op: GroundOperator, state: ObjectCentricState, step: StepFn, cap: int,
              noop_keeps_grip: bool = False) -> SkillOutcome:
    """Execute the skill of ``op`` from ``state`` (see the module docstring); ``noop_keeps_grip``: the no-op
    keeps the gripper command of the hold state (:func:`~slap_bench.baselines.common.hold_action`)."""
    atoms = system.abstract(state)[0]
    if not op.applicable(atoms):
        state, success, out = step(hold_action(system, state if noop_keeps_grip else None), noop_label(op))
        return SkillOutcome(state, 1, False, False, success, out)
    target = system.atom_table.to_mask(op.apply(atoms))
    controller = SkillController(system.skill(op.name), op)
    controller.reset(state)
    label = str(op)
    steps, reached, success, out = 0, False, False, False
    while steps < cap:
        state, success, out = step(np.asarray(controller.act(state), dtype=np.float32), label)
        steps += 1
        reached = bool(np.array_equal(system.atom_masks(state)[0], target))
        if reached or success or out:
            break
    return SkillOutcome(state, steps, True, reached, success, out)


def decode_hrl_action(action: np.ndarray, low_dim: int, threshold: float = 0.5) -> tuple[str, int | np.ndarray]:
    """The paper's HRL action ``[low-level (low_dim), one activation per ground skill]``: ``("skill", j)``
    for the arg-max skill if its activation exceeds ``threshold``, else ``("low", low-level action)``."""
    action = np.asarray(action, dtype=np.float64).reshape(-1)
    low, activations = action[:low_dim], action[low_dim:]
    if activations.size and float(activations.max()) > threshold:
        return "skill", int(np.argmax(activations))
    return "low", low
