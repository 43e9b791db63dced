"""Software-in-the-loop Quanser Qball-X4 quadrotor speaking MAVLink 2 over UDP."""

__version__ = "0.1.0"
