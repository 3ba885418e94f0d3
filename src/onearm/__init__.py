"""onearm: a one-armed robot that teaches itself to crawl with a real-time neural network.

The packages, from the bottom up (docs/architecture.md): ``records`` (a run on disk:
atomic writes, the run folder, its writer), ``sensing`` (the MPU6050 specification, its
simulated chip, the stroke estimator), ``hardware`` (drivers and fake devices), ``robots``
(the kinematic, simulated and real robots), ``tasks`` (what a stroke must achieve),
``learner`` (network, optimizers, the generation loop), ``studies`` (sweeps),
``reports``, ``baselines`` and ``cli``.

Importing onearm registers the Gymnasium environments ``onearm/Crawler-v2`` and
``onearm/CrawlerGoal-v1`` (see :mod:`onearm.env`) as soon as Gymnasium itself is imported,
by their entry-point strings: importing onearm imports neither Gymnasium nor MuJoCo.
"""

import sys

__version__ = "0.1.0"

GYM_ENV_ID = "onearm/Crawler-v2"
GYM_GOAL_ENV_ID = "onearm/CrawlerGoal-v1"
#: id, entry point, strokes per episode
GYM_ENVS = ((GYM_ENV_ID, "onearm.env:OnearmCrawlerEnv", 50),
            (GYM_GOAL_ENV_ID, "onearm.env:OnearmCrawlerGoalEnv", 10))


def register_gymnasium(gym) -> None:
    """Register :data:`GYM_ENVS` with the ``gymnasium`` module (idempotent)."""
    for env_id, entry_point, steps in GYM_ENVS:
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


class _RegisterWhenGymnasiumLoads:
    """An import hook: when ``gymnasium`` is first imported, register the environment right
    after its module has run (then the hook leaves ``sys.meta_path``). A mere lookup
    (``importlib.util.find_spec``) imports nothing. Costs nothing until then."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        for finder in sys.meta_path:  # the ordinary finders locate it
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            if self in sys.meta_path:
                sys.meta_path.remove(self)
            register_gymnasium(module)

        spec.loader.exec_module = exec_module
        return spec


if "gymnasium" in sys.modules:
    register_gymnasium(sys.modules["gymnasium"])
elif not any(isinstance(f, _RegisterWhenGymnasiumLoads) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterWhenGymnasiumLoads())
