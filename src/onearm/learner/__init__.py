"""The learner: the network, its optimizers and learning-rate schedules, the angle maps,
the generation loop, the physical tasks' exploration and trust region, and the run's
records (resume, atomic writes).

May import errors, stopping, config, tasks, robots (the protocol) and factory (the loop
builds a run's parts); network, optim and angles import nothing but numpy.
"""
