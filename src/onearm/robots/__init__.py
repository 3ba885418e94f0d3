"""Robots the learner can drive: kinematic (paper's simulation), sim (MuJoCo), pi (real)."""
