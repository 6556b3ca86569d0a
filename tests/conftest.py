import os

# Headless rendering for the tests that render (must be set before MuJoCo is imported).
os.environ.setdefault("MUJOCO_GL", "egl")
