"""unigait: full-body 3D gait planning for biped humanoids by constrained trajectory optimisation.

Implements and extends Yi, Tian, Chen, "A Universal 3D Gait Planning Based on Comprehensive
Motion Constraints".  Conventions everywhere: SI units, radians, world frame x forward, y left,
z up, gravity ``unigait.constants.GRAVITY`` along -z.
"""

__version__ = "0.1.0"
