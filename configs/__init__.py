"""The shipped configuration files (YAML), installed as package data of ``forceplan.configs``.

``defaults.yaml``: board, masses, pose, grasps, wrench box, IK, task parameters, limits and
the planners' options; ``scene.yaml``: the table and the board's scene; ``training*.yaml``:
the learned proposer; ``tasks/``: example task files. Read them through
:func:`forceplan.planner.config.configs_dir`.
"""
