"""sb3-odirl: ODIRL (Off-Dynamics Inverse Reinforcement Learning from Hetero-Domain) for Stable-Baselines3."""

from sb3_odirl.baselines import AIRL, BC, GAIL
from sb3_odirl.dynail import DYNAIL
from sb3_odirl.dynamics import DynamicsDifference
from sb3_odirl.i2l import I2L
from sb3_odirl.odirl import ODIRL, ODIRLTrainer, dd_logit_offsets
from sb3_odirl.reward_env import LearnedRewardVecEnv, learned_reward_env
from sb3_odirl.sail import SAIL
from sb3_odirl.surrogate_irl import SurrogateIRL
from sb3_odirl.transfer import AIRLOnSource

__all__ = [
    "AIRL",
    "BC",
    "DYNAIL",
    "GAIL",
    "I2L",
    "ODIRL",
    "SAIL",
    "AIRLOnSource",
    "DynamicsDifference",
    "LearnedRewardVecEnv",
    "ODIRLTrainer",
    "SurrogateIRL",
    "dd_logit_offsets",
    "learned_reward_env",
]
__version__ = "0.1.0"
