"""The block-decomposition agent's side of the project (paper section 4).

Its training domains (:mod:`agents.block.domains`: generated concave regions with reflex
corners of every severity); the environment is :mod:`agents.envs.block_env`, which scores and
makes every split with :mod:`dmsh_cad.decompose`'s own code (the geometric splitter is its
baseline and its demonstrator).
"""
