"""Physical constants shared by every part of unigait (symbolic model, verifier, simulator)."""

#: Gravitational acceleration [m/s^2], acting along world -z.  Pinocchio's default; set explicitly
#: on every Pinocchio and MuJoCo model so all engines agree.
GRAVITY: float = 9.81
