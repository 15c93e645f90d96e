"""Training loops: a generic minibatch trainer and the FM/IM training entry points."""

from neuroplan.training.fm_im import split_by_setup, train_fm, train_im
from neuroplan.training.loop import FitResult, fit

__all__ = ["FitResult", "fit", "split_by_setup", "train_fm", "train_im"]
