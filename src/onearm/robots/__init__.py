"""Robots the learner can drive, behind one protocol (``base``): the kinematic stand-in
(the paper's simulation), ``sim`` (MuJoCo) and ``pi`` (the real robot); the stroke timing
they share (``stroke``) and the pose on the floor (``pose``).

base, kinematic, stroke and pose import only errors; ``sim`` adds sensing; ``pi`` adds
hardware, config and stopping.
"""
