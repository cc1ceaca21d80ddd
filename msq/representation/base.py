"""The contract every motion representation meets, and the registry behind
`get_representation(name)`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np


class Representation(ABC):
    """Maps joints `(T, 22, 3)` (metres, z-up world frame) to features `(T', D)` and back.

    `channel_joint[c]` is the joint that owns feature channel c (root channels belong to the
    pelvis, foot contacts to the leg joints), which is all that body-part scales need.
    """

    name: str
    dim: int
    # channels `decode` sums over time (h3d263: yaw and planar root velocities), where a small
    # per-frame bias becomes a drift that grows with the length of the motion
    integrated_channels: tuple[int, ...] = ()
    # whether `to_root_relative` / `from_root_relative` exist (an exact linear re-parametrisation
    # a model may learn in instead of the features themselves)
    has_root_relative: bool = False

    @property
    @abstractmethod
    def channel_joint(self) -> np.ndarray:
        """`(D,)` int array: the joint index each channel belongs to."""

    @abstractmethod
    def encode(self, joints: np.ndarray) -> np.ndarray:
        """Joints `(T, 22, 3)` -> features `(T', D)` float32."""

    @abstractmethod
    def decode(self, features: np.ndarray) -> np.ndarray:
        """Features `(T', D)` (or `(B, T', D)`) -> joints `(T', 22, 3)` z-up float32."""

    @abstractmethod
    def canonicalize(self, joints: np.ndarray) -> np.ndarray:
        """The joints `(T', 22, 3)` that `decode(encode(joints))` reproduces: for h3d263 the
        motion retargeted to the canonical body, on the floor, starting at the origin, facing +y."""

    def to_root_relative(self, features: Any) -> Any:
        """Features `(..., D)` -> the same channels with every non-root joint taken relative to
        the root; only where `has_root_relative`."""
        raise ValueError(f"representation {self.name!r} has no root-relative form")

    def from_root_relative(self, features: Any) -> Any:
        """The exact inverse of `to_root_relative`."""
        raise ValueError(f"representation {self.name!r} has no root-relative form")

    def channels(self, joints: Iterable[int]) -> np.ndarray:
        """Sorted channel indices `(C,)` of the features that belong to the given joints."""
        wanted = np.isin(self.channel_joint, np.fromiter(joints, dtype=np.int64))
        return np.flatnonzero(wanted)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dim={self.dim})"


_REGISTRY: dict[str, Callable[..., Representation]] = {}


def register_representation(name: str, factory: Callable[..., Representation]) -> None:
    """Make `get_representation(name)` build representations with `factory(**kwargs)`."""
    _REGISTRY[name] = factory


class UnknownRepresentationError(ValueError, KeyError):
    """A representation name that is not registered: a ValueError for the command lines, a
    KeyError for callers that look names up."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def get_representation(name: str, **kwargs) -> Representation:
    """A representation by name: `"h3d263"` (HumanML3D features) or `"joints66"` (global
    positions), or any registered by `register_representation`."""
    if name not in _REGISTRY:
        raise UnknownRepresentationError(f"unknown representation {name!r}; available: "
                                         f"{sorted(_REGISTRY)}")
    return _REGISTRY[name](**kwargs)


def available_representations() -> list[str]:
    return sorted(_REGISTRY)
