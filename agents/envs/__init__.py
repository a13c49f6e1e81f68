"""Gymnasium environments of the paper (section 3.1 for the mesher).

So far: the reward terms and the reference-vertex score (`reward.py`) and the polar observation
(`state.py`); the environment itself, its repair loop and the expert are still to come.
"""
