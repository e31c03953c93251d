"""sb3-odirl: ODIRL (Off-Dynamics Inverse Reinforcement Learning from Hetero-Domain) for Stable-Baselines3."""

from sb3_odirl.dynamics import DynamicsDifference

__all__ = ["DynamicsDifference"]
__version__ = "0.1.0"
