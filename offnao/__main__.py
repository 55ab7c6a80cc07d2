"""``python -m offnao``: the same entry point as the ``offnao`` console script."""

from offnao.entry import run

run()
