"""Learning: excitation, data collection, acceleration, offline training, checkpoints."""

from nacjax.acceleration import (
    acceleration,
    finite_difference_acceleration,
    spline_acceleration,
)
from nacjax.training.dataset import Dataset, DatasetError, collect
from nacjax.training.excitation import (
    MultisineExcitation,
    SinusoidExcitation,
    multisine_commands,
    sinusoid_commands,
)
from nacjax.training.recipe import (
    NETWORK_DEFAULTS,
    collect_plant,
    excitation_for,
    load_target_plant,
    train_plant,
)
from nacjax.training.splits import split
from nacjax.training.train import TrainConfig, TrainResult, evaluate, train

__all__ = [
    "collect_plant",
    "NETWORK_DEFAULTS",
    "Dataset",
    "DatasetError",
    "excitation_for",
    "load_target_plant",
    "train_plant",
    "MultisineExcitation",
    "SinusoidExcitation",
    "TrainConfig",
    "TrainResult",
    "acceleration",
    "collect",
    "evaluate",
    "finite_difference_acceleration",
    "multisine_commands",
    "sinusoid_commands",
    "spline_acceleration",
    "split",
    "train",
]
