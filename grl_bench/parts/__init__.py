"""Agent building blocks on the field: the particle critic, the Gaussian actor, the energy and
Langevin policies, exploration, discrete policies, action discovery, the dynamics model and
InfoNCE (docs/design.md §3, §4).

Imports the field and the agent protocol (``grl_bench.agent``), never ``grl_bench.harness``.
"""
