"""The MuJoCo robot: the physics model (``physics``) and the robot that performs strokes
and measures them through the simulated MPU6050 (``robot``).

May import errors, robots and sensing. MuJoCo itself is imported when a model is built.
"""
