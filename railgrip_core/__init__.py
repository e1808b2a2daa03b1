"""railgrip_core: the dynamic wheel-rail grip model of Lewandowski et al. (2022), its nonsmooth solver,
torque profiles, onset analysis and MCAP bag I/O. Pure Python + numpy; never imports ROS."""

__version__ = "0.1.0"
