"""Torch models: forward model, inverse model, their losses, normalisation and checkpoints."""

from neuroplan.models.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from neuroplan.models.fm import ForwardModel
from neuroplan.models.im import InverseModel
from neuroplan.models.losses import action_loss, geodesic_angle, state_loss

__all__ = [
    "ForwardModel",
    "InverseModel",
    "action_loss",
    "geodesic_angle",
    "load_checkpoint",
    "read_checkpoint",
    "save_checkpoint",
    "state_loss",
]
