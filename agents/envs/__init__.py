"""Gymnasium environments of the paper (section 3.1 for the mesher).

Only the reward terms and the reference-vertex score exist so far (`reward.py`); the environment
itself is the subject of the meshing-environment issue.
"""
