"""Running and reporting: the runner and its evaluation, sweeps (``bench``), the reference
scores, typed results and their provenance, scoring, recording and the leaderboards
(docs/design.md §2, §6).

Builds on the engine below it (``grl_bench.agent``, ``grl_bench.envs``, ``grl_bench.field``);
nothing below imports it. The CLI (``grl_bench.cli``) stands on top.
"""
