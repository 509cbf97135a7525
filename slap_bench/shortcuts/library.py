"""The shortcut library on disk: candidate data, a manifest, and one policy per learned shortcut.

Layout under ``root``::

    data.json            candidates (atoms as strings, object types, option costs, rollout hits, pruned or not)
    start_states.npz     start states per candidate id (loaded with allow_pickle=False)
    manifest.json        per shortcut: status, training metrics, policy file and its sha256
    <id>/policy.pt       torch state_dict (weights_only load), <id>/metrics.json

Every file is written atomically; a training run killed at any point resumes with the finished
shortcuts intact.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, format_atoms
from slap_bench.abstractions.system import System
from slap_bench.io import CorruptFileError, atomic_save_npz, atomic_write_json, sha256_file
from slap_bench.planning.graph import Edge, PlanningGraph
from slap_bench.shortcuts.candidates import ShortcutCandidate
from slap_bench.shortcuts.mdp import PolicyController, shortcut_actions
from slap_bench.shortcuts.substitution import match_node_pairs
from slap_bench.shortcuts.training import load_policy

FORMAT_VERSION = 1
_ATOM = re.compile(r"^(\w+)\((.*)\)$")


def parse_atom(text: str, types: dict[str, str]) -> GroundAtom:
    match = _ATOM.match(text.strip())
    if not match:
        raise ValueError(f"not an atom: {text!r}")
    names = [n.strip() for n in match.group(2).split(",") if n.strip()]
    try:
        return GroundAtom(match.group(1), tuple(Object(n, types[n]) for n in names))
    except KeyError as exc:
        raise ValueError(f"atom {text!r} names an object with no recorded type: {exc}") from None


def parse_atoms(texts: list[str], types: dict[str, str]) -> AbstractState:
    return frozenset(parse_atom(t, types) for t in texts)


def save_candidates(
    root: Path, candidates: list[ShortcutCandidate], kept: set[str], info: dict[str, Any], objects: tuple[Object, ...]
) -> None:
    types = {o.name: o.type for o in objects}
    records = [
        {
            "id": c.id,
            "source": format_atoms(c.source),
            "target": format_atoms(c.target),
            "add": format_atoms(c.add_effects),
            "delete": format_atoms(c.delete_effects),
            "task_seeds": c.task_seeds,
            "num_start_states": int(len(c.start_states)),
            "option_cost": c.option_cost,
            "max_saving": c.max_saving,
            "rollout_hits": c.rollout_hits,
            "kept": c.id in kept,
        }
        for c in candidates
    ]
    atomic_save_npz(root / "start_states.npz", **{c.id: c.start_states for c in candidates if c.id in kept})
    atomic_write_json(root / "data.json", {"version": FORMAT_VERSION, "object_types": types, **info, "candidates": records})


def load_candidates(root: Path) -> tuple[list[ShortcutCandidate], set[str], dict[str, Any]]:
    """Candidates saved by :func:`save_candidates`; kept ones carry their start states."""
    data = read_json(root / "data.json")
    types = data["object_types"]
    try:
        with np.load(root / "start_states.npz", allow_pickle=False) as npz:
            starts = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise CorruptFileError(f"{root / 'start_states.npz'} is unreadable ({exc}); delete {root} to rebuild it") from None
    candidates, kept = [], set()
    for r in data["candidates"]:
        cand = ShortcutCandidate(
            r["id"],
            parse_atoms(r["source"], types),
            parse_atoms(r["target"], types),
            starts.get(r["id"], np.zeros((0, 0))),
            list(r["task_seeds"]),
            r["option_cost"],
            r["rollout_hits"],
            r["max_saving"],
        )
        candidates.append(cand)
        if r["kept"]:
            kept.add(r["id"])
    return candidates, kept, data


def read_json(path: Path) -> dict[str, Any]:
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise
    except (OSError, json.JSONDecodeError) as exc:
        raise CorruptFileError(f"{path} is not valid JSON ({exc}); delete it (or its folder) to rebuild it") from None
    if not isinstance(data, dict) or data.get("version") != FORMAT_VERSION:
        raise CorruptFileError(f"{path} has an unknown format (expected version {FORMAT_VERSION})")
    return data


@dataclass
class LearnedShortcut:
    """A trained shortcut ready for planning."""

    id: str
    source: AbstractState
    target: AbstractState
    policy_objects: list[Object]
    policy: Any
    eval_success: float
    actions: str = "joint"  # its action map (see slap_bench.shortcuts.mdp.shortcut_actions)

    @cached_property  # read for every node pair that the planner matches against this shortcut
    def add_effects(self) -> frozenset[GroundAtom]:
        return self.target - self.source

    @cached_property
    def delete_effects(self) -> frozenset[GroundAtom]:
        return self.source - self.target


class Manifest:
    """``manifest.json``: one entry per shortcut the run decided to train."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = root / "manifest.json"
        if self.path.exists():
            self.data = read_json(self.path)
        else:
            self.data = {"version": FORMAT_VERSION, "shortcuts": {}}

    @property
    def entries(self) -> dict[str, dict[str, Any]]:
        return self.data["shortcuts"]

    def record(self, shortcut_id: str, entry: dict[str, Any]) -> None:
        self.entries[shortcut_id] = entry
        atomic_write_json(self.path, self.data)

    def is_done(self, shortcut_id: str) -> bool:
        """Finished, with its policy file present and matching the recorded hash."""
        entry = self.entries.get(shortcut_id)
        if not entry or entry.get("status") != "done":
            return False
        policy = self.root / entry["policy"]
        if not policy.exists():
            return False
        if sha256_file(policy) != entry["policy_sha256"]:
            raise CorruptFileError(
                f"checkpoint {policy} does not match the sha256 in {self.path}; "
                f"delete {policy.parent} to retrain that shortcut"
            )
        return True


def trained_within(manifest: Manifest, max_env_steps: int | None) -> set[str]:
    """Ids of the finished shortcuts trained within the first ``max_env_steps`` RL steps (all if None).

    Training goes in value order, so this is the longest value-ordered prefix whose steps fit the budget:
    the library SLAP would have had with that smaller RL budget.
    """
    done = [(sid, e) for sid, e in manifest.entries.items() if manifest.is_done(sid)]
    if max_env_steps is None:
        return {sid for sid, _ in done}
    done.sort(key=lambda item: (-float(item[1].get("value", 0.0)), item[0]))
    chosen, spent = set(), 0
    for sid, entry in done:
        spent += int(entry.get("env_steps", 0))
        if spent > max_env_steps:
            break
        chosen.add(sid)
    return chosen


def load_library(
    root: Path, system: System, net_arch: tuple[int, ...], max_env_steps: int | None = None
) -> list[LearnedShortcut]:
    """Every finished shortcut whose deterministic policy succeeded at least once in training eval
    (with ``max_env_steps``: only those trained within that RL step budget, see :func:`trained_within`)."""
    if not (root / "manifest.json").exists():
        return []
    manifest = Manifest(root)
    types = read_json(root / "data.json")["object_types"]
    within = trained_within(manifest, max_env_steps)
    learned = []
    for sid, entry in sorted(manifest.entries.items()):
        if sid not in within or entry["eval_success"] <= 0.0:
            continue
        objects = [Object(n, types[n]) for n in entry["policy_objects"]]
        obs_dim = sum(system.feature_dim(o.type) for o in objects)
        actions = entry.get("actions", "joint")  # absent in libraries trained before action maps existed
        act_dim = shortcut_actions(system, actions).dim
        try:
            policy = load_policy(root / entry["policy"], obs_dim, act_dim, net_arch)
        except Exception as exc:
            raise CorruptFileError(f"cannot load checkpoint {root / entry['policy']}: {exc}") from None
        learned.append(
            LearnedShortcut(
                sid,
                parse_atoms(entry["source"], types),
                parse_atoms(entry["target"], types),
                objects,
                policy,
                entry["eval_success"],
                actions,
            )
        )
    return learned


def shortcut_provider(
    system: System,
    learned: list[LearnedShortcut],
    substitution: bool = True,
    keep_grip: bool = False,
    grip_index: int = -1,
    stochastic: bool = True,
    attempts: int = 1,
    seed_from_state: bool = True,
    retries: int = 0,
    max_steps: int | None = None,
) -> Callable[[PlanningGraph], list[Edge]]:
    """Edges for every forward non-adjacent node pair that a learned shortcut matches: exactly, or (with
    ``substitution``) under an object substitution. One shortcut per pair: an exact match wins, then the
    match whose effects cover most of the pair's. A stochastic policy gets ``attempts`` parallel edges,
    each with its own seeded draws; the planner simulates all and keeps the cheapest that succeeds. Up to
    ``retries`` further samples follow, each simulated only while every earlier one failed. ``max_steps`` caps
    the steps of a shortcut edge (None: the planner's ``t_eval``)."""

    def provide(graph: PlanningGraph) -> list[Edge]:
        allowed = graph.shortcut_targets()
        chosen: dict[tuple[int, int], tuple[LearnedShortcut, dict[Object, Object]]] = {}
        for sc in learned:
            s, t = graph.node_ids.get(sc.source), graph.node_ids.get(sc.target)
            if s is not None and t is not None and allowed[s] >> t & 1:
                chosen[(s, t)] = (sc, {})
                allowed[s] &= ~(1 << t)
        if substitution:  # then the shortcut with most effects, the first of them on a tie
            by_score = sorted(learned, key=lambda sc: -(len(sc.add_effects) + len(sc.delete_effects)))
            effects = [(sc.add_effects, sc.delete_effects) for sc in by_score]
            for pair, (k, sigma) in match_node_pairs(effects, graph.nodes, allowed).items():
                chosen[pair] = (by_score[k], sigma)
        edges = []
        for s, t in sorted(chosen):
            sc, sigma = chosen[(s, t)]
            objects = [sigma.get(o, o) for o in sc.policy_objects]
            for attempt in range(attempts + retries if stochastic else 1):
                label = f"shortcut[{sc.id}]" + (f"#{attempt}" if attempt else "")

                def make(sc: LearnedShortcut = sc, objects: list[Object] = objects, label: str = label,
                         attempt: int = attempt) -> PolicyController:
                    return PolicyController(system, sc.policy, objects, label, keep_grip, grip_index, stochastic,
                                            attempt, seed_from_state, sc.actions)

                # the controller sees only its objects and seeds from its start state (or its label) and
                # attempt, never from the target: the samples of one substitution share their rollouts
                edges.append(Edge(s, t, label, make, is_shortcut=True, shortcut_id=sc.id,
                                  retry=attempt >= attempts, max_steps=max_steps,
                                  rollout_key=(sc.id, tuple(objects), attempt)))
        return edges

    return provide
