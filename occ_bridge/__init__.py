"""The CAD-kernel side of dmsh-cad: the only package that imports OCP.

Loading STEP files and CadQuery/build123d shapes, topology extraction, edge sampling and UV
evaluation arrive with the surface-pipeline issue; this package is empty until then.
"""
