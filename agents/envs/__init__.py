"""Gymnasium environments of the paper (section 3.1 for the mesher, section 5 for hole cuts).

The reward terms and the reference-vertex score (`reward.py`), the polar observation
(`state.py`) and the meshing environment (`mesh_env.py`, registered as ``dmsh/QuadMesh-v0``).
The rule-based expert that plays it is ``agents.mesher.expert``, the learned agent
``agents.mesher.psac`` (trained by ``python -m agents.train mesher``).
The hole-decomposition environment (`hole_env.py`, ``dmsh/HoleCut-v0``): dual-ray cuts from a
hole's pole, seen as two binary masks; the geometric chooser plays it (``expert_action``).
"""

import gymnasium as gym

if "dmsh/QuadMesh-v0" not in gym.registry:
    gym.register(id="dmsh/QuadMesh-v0", entry_point="agents.envs.mesh_env:MeshEnv")
if "dmsh/HoleCut-v0" not in gym.registry:
    gym.register(id="dmsh/HoleCut-v0", entry_point="agents.envs.hole_env:HoleEnv")
