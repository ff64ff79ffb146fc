"""adrc_companion: the improved ADRC of Zhu et al. (Drones 2022, 6, 350) as a MAVLink companion."""

__version__ = "0.1.0"
