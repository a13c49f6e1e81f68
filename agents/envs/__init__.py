"""Gymnasium environments of the paper (section 3.1 for the mesher).

So far: the reward terms and the reference-vertex score (`reward.py`), the polar observation
(`state.py`) and the meshing environment (`mesh_env.py`, registered as ``dmsh/QuadMesh-v0``);
the rule-based expert and the profile are still to come.
"""

import gymnasium as gym

if "dmsh/QuadMesh-v0" not in gym.registry:
    gym.register(id="dmsh/QuadMesh-v0", entry_point="agents.envs.mesh_env:MeshEnv")
