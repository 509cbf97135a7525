"""The slap_bench leaderboard: versioned submission schema, validation, statistics, determinism
certificates and the rendered tables.

Entry point: ``python -m slap_bench.leaderboard {schema,validate,convert,stats,certify,render}``.

This package's ``__init__`` imports nothing on purpose: the harness imports
:mod:`slap_bench.leaderboard.registry` (static data) without pulling in pydantic, numpy or the envs.
"""

SCHEMA_VERSION = "1.0"
