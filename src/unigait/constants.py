"""Physical constants shared by every part of unigait (symbolic model, verifier, simulator)."""

#: Gravitational acceleration [m/s^2], acting along world -z.  Pinocchio's default; set explicitly
#: on every Pinocchio and MuJoCo model so all engines agree.
GRAVITY: float = 9.81

#: The part of each swing (fractions of liftoff -> touchdown) where the swing sole keeps the
#: gait's ``swing_clearance`` above the ground (planned on a grid, ``terms.add_clearance_grid``, verified at 1 kHz).
CLEARANCE_WINDOW: tuple[float, float] = (0.2, 0.8)
