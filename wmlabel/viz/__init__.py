"""Inspection of any stage's output: rerun recordings (``wmlabel.viz.rerun``) and static matplotlib
figures (``wmlabel.viz.plot``). Import the submodule you need; rerun and matplotlib load lazily."""
