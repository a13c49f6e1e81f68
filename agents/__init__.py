"""The learning side of dmsh-cad: the 2D geometry kernel, environments, agents, training.

Importable without OCP and without torch (torch is imported only by the modules that train or
run networks).
"""
