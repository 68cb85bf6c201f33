"""What the cart's two worlds share (the kinematic base, ``sim.cart.CartWorld``, and the wheeled one,
``sim.cart_wheels.WheeledCartWorld``): the links they report and the collision watch that ends a period."""

from __future__ import annotations

from .contacts import Collision, CollisionWatch
from .scene import EyeInHandScene

__all__ = ["CartScene", "LINKS"]

#: The bodies whose poses :meth:`CartScene.link_poses` reports, base first.
LINKS = ("chassis", "turret", "upper_arm", "forearm")


class CartScene(EyeInHandScene):
    """A room with the cart in it: ``collision`` is the first contact of the cart or the arm with the room
    (None until one), ``period`` what the last period measured."""

    def _watching(self, watch: CollisionWatch) -> None:
        """Stop each period at the first contact ``watch`` reports (called by ``_attach_robot``)."""
        self._watch = watch
        self.collision: Collision | None = None
        self.period: dict[str, float] = {}

    def _collided(self) -> bool:
        """After a physics step: whether the cart or its arm touched the room (``collision`` says where)."""
        hit = self._watch.first(self.data)
        if hit is not None:
            self.collision = hit
            return True
        return False

    def _link_bodies(self) -> list[int]:
        return [self.model.body(name).id for name in LINKS]
