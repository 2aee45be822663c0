"""Informative input design for DMDc system identification (Ott, Kochenderfer, Boyd).

The numerical core (``identification``, ``dmdc``, ``design``, ``epochs``, ``plants``) imports
no ROS; the nodes under ``nodes/`` are thin adapters over it.
"""

__version__ = "0.1.0"
