"""fall_diagram: HRP-4 falls with adaptive PD gains, as Drake systems in one Diagram.

Implements Samy, Bouyarmane and Kheddar, "QP-based Adaptive-Gains Compliance Control in
Humanoid Falls" (ICRA 2017).
"""

__version__ = "0.1.0"
