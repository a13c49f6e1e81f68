"""The meshing agent: the rule-based expert (``expert``), P-SAC (``psac``), fast batched inference
of the shipped weights (``policy``) and the training / evaluation domains (``domains``)."""
