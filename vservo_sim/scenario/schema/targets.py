"""The scenario file's ``[[targets]]`` tables, tagged by ``type``: the union of the target models that the feature
modules declare (:func:`vservo_sim.features.target.target_models`), so that a new feature type is a new ``type``
here without an edit; an unknown ``type`` is refused, naming the known ones."""

from __future__ import annotations

from typing import Annotated, Union

from pydantic import Field

from ...features.target import TargetModel, target_models

__all__ = ["TARGET_MODELS", "Target", "TargetModel"]

#: Every target model, sorted by ``type`` name.
TARGET_MODELS: tuple[type[TargetModel], ...] = target_models()

Target = Annotated[Union[TARGET_MODELS], Field(discriminator="type")]  # noqa: UP007
