"""Reports made from a run directory alone: the records reader, the paper's generation
table, the figures, the animation of recorded strokes.

May import errors and learner (the records' layout); matplotlib only inside functions.
"""
