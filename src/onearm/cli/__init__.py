"""The ``onearm`` command: the parser (flags generated from RunConfig, cli/options.py),
one module per group of subcommands, the progress line and the stderr log handler.

May import every other package; nothing imports it (but ``onearm.__main__``). Command
modules import no heavy optional package (MuJoCo, matplotlib, pyarrow, Ray) at module level.
"""
