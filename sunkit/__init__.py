"""sunkit: non-contact phenotyping of sunflower heads from RGB-D captures.

Geometry is in millimetres, camera frame x right, y down, z forward.
Heavy dependencies (torch, open3d, plotly) load only in the subpackages that need them.
"""

__version__ = "0.1.0"
