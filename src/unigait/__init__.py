"""unigait: full-body 3D gait planning for biped humanoids by constrained trajectory optimisation.

Implements and extends Yi, Tian, Chen, "A Universal 3D Gait Planning Based on Comprehensive
Motion Constraints".  Conventions everywhere: SI units, radians, world frame x forward, y left,
z up, gravity ``unigait.constants.GRAVITY`` along -z.
"""

import os as _os

# IPOPT's linear algebra (MUMPS on CasADi's OpenBLAS) runs single-threaded unless the caller says
# otherwise: on the small KKT systems of a gait, OpenBLAS threads spend their time spinning
# (measured on the dynamic preset: 10.4 s of 14.6 s CPU was system time, and the solve 25 %
# slower, than with one thread).  Read when the library loads, so set before the first solve.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
