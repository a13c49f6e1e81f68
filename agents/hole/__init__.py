"""The hole-decomposition agent's side of the project (paper section 5).

Its domains (:mod:`agents.hole.domains`: generated holed regions, and the loader of the blocks
``python -m agents.dump_blocks`` takes from STEP models); the environment is
:mod:`agents.envs.hole_env`. The trained agent as the pipeline's hole chooser
(``decompose="agent"``) is :mod:`agents.hole.chooser`; ``python -m agents.evaluate hole`` is
:mod:`agents.hole.evaluate`.
"""
