"""Bridges from ovde's explorers to other RL libraries.

- :mod:`ovde.integrations.sb3`: Stable-Baselines3 algorithms (``OVDTQC`` on sb3-contrib's
  TQC, ``OACSAC`` on SB3's SAC) whose rollouts act with the OVD-Explorer or DOAC behaviour
  policy. Needs the ``sb3`` extra (``pip install ovde[sb3]``); see docs/sb3.md.

Nothing here is imported by ``import ovde``: each bridge imports its library on first use.
"""
