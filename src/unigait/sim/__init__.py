"""MuJoCo replay of planned gaits: the robot as MJCF (``mjcf``) and the replay (``replay``)."""
