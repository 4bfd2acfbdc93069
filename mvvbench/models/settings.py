"""Which training settings say how a fit looks and how fast it runs, not what it computes.

The one definition both the stage keys (``mvvbench.experiments.common.training_config``) and a
checkpoint folder's record of its fit (``mvvbench.models.train``) leave these out of: changing
one never retrains. Their values are ``conf/train/default.yaml``'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

PRESENTATION_KEYS: tuple[str, ...] = ("enable_progress_bar", "num_workers", "checkpoint_every_epochs")


def computing_settings(train: Mapping[str, Any]) -> dict[str, Any]:
    """The ``train`` settings that change what a fit computes (all but :data:`PRESENTATION_KEYS`)."""
    return {key: value for key, value in train.items() if key not in PRESENTATION_KEYS}


def presentation_settings(train: Mapping[str, Any]) -> dict[str, Any]:
    """The ``train`` settings in :data:`PRESENTATION_KEYS`."""
    return {key: train[key] for key in PRESENTATION_KEYS}
