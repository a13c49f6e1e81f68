"""The meshing agent's policies: the rule-based expert (and, later, P-SAC)."""
