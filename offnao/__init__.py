"""offnao: replay, explain and export robot-soccer ball models and goalie decisions.

The composition root (docs/architecture.md): ``offnao.pipeline`` composes the steps, ``offnao.cli``
is the command line, ``offnao.inspect``, ``offnao.sinks`` and ``offnao.eval`` consume replays.
Nothing imports ``offnao``.
"""
