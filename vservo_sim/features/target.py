"""A feature type's table in a scenario file (``[[targets]]``, docs/scenarios.md), declared by its own module.

Each module of ``features/`` that a scenario may name declares, in its own block, one :class:`TargetModel`
subclass per ``type = "..."`` it answers to: the keys of its table (pydantic, unknown keys refused, values
checked by :mod:`vservo_sim.values`) and :meth:`TargetModel.build`, the features the table describes. Nothing
registers itself: :func:`target_models` walks the package's modules and collects the models they define, and the
schema's ``Target`` union is made of them. A new feature type is therefore its module, and nothing else here.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import typing
from abc import abstractmethod
from functools import cache
from typing import TYPE_CHECKING, ClassVar

from ..values import _Target

if TYPE_CHECKING:
    from .base import Feature

__all__ = ["TargetModel", "UnknownPreset", "target_models", "presets_text"]


class UnknownPreset(ValueError):
    """A ``features = "..."`` preset that the target's type does not have."""


class TargetModel(_Target):
    """One ``[[targets]]`` table: its ``type`` tag (a ``Literal`` of one name), its keys, and its features.

    ``features`` (a selection) is either component names, kept by :class:`~vservo_sim.features.SelectedFeature`,
    or the name of one of the type's :attr:`presets`.
    """

    #: ``features = "<preset>"`` -> the components it keeps; ``()``: :meth:`build` reads the preset itself (the
    #: reduced sphere), and every component of what it builds is kept.
    presets: ClassVar[dict[str, tuple[str, ...]]] = {}

    @abstractmethod
    def build(self) -> list[Feature]:
        """The features of this table, before the selection (``points`` gives one Point per entry); every type's
        model defines it (:func:`target_models` refuses one that does not).

        Raises:
            ValueError: the table describes no valid primitive (the message says why).
        """

    @classmethod
    def type_name(cls) -> str:
        """The ``type = "..."`` this model answers to."""
        return typing.get_args(cls.model_fields["type"].annotation)[0]

    def selection(self) -> list[str] | None:
        """The component names to keep (None: all of them).

        Raises:
            UnknownPreset: ``features`` names a preset this type does not have (the message lists the presets).
        """
        sel = self.features
        if sel is None:
            return None
        if isinstance(sel, str):
            if sel not in self.presets:
                raise UnknownPreset(f"unknown preset {sel!r} for a {self.type_name()} (presets: {presets_text()})")
            return list(self.presets[sel]) or None
        return list(sel)


@cache
def target_models() -> tuple[type[TargetModel], ...]:
    """Every target model that a module of this package defines, sorted by ``type`` name.

    Raises:
        TypeError: two models answer to the same ``type``, or a model builds nothing (no :meth:`TargetModel.build`).
    """
    package = importlib.import_module(__package__)
    found: dict[str, type[TargetModel]] = {}
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__package__}.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__ or not issubclass(cls, TargetModel) or "type" not in cls.model_fields:
                continue
            name = cls.type_name()
            if cls.build is TargetModel.build:
                raise TypeError(f'target type "{name}" ({module.__name__}.{cls.__qualname__}) declares no build()')
            if name in found:
                twice = f"{found[name].__module__}.{found[name].__qualname__}, {module.__name__}.{cls.__qualname__}"
                raise TypeError(f'target type "{name}" is declared twice: {twice}')
            found[name] = cls
    return tuple(found[name] for name in sorted(found))


def presets_text() -> str:
    """The presets of every target type, for messages: ``length on a segment, reduced on a sphere``."""
    return ", ".join(f"{p} on a {m.type_name()}" for m in target_models() for p in m.presets) or "none"
