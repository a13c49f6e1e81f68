"""Gymnasium environments of the paper (section 3.1 for the mesher).

The reward terms and the reference-vertex score (`reward.py`), the polar observation
(`state.py`) and the meshing environment (`mesh_env.py`, registered as ``dmsh/QuadMesh-v0``).
The rule-based expert that plays it is ``agents.mesher.expert``, the learned agent
``agents.mesher.psac`` (trained by ``python -m agents.train mesher``).
"""

import gymnasium as gym

if "dmsh/QuadMesh-v0" not in gym.registry:
    gym.register(id="dmsh/QuadMesh-v0", entry_point="agents.envs.mesh_env:MeshEnv")
