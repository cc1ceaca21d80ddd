"""Stage 2's scene condition: an affordance map on a crop as about 128 condition tokens.

    AffordanceTokens(config)(xyz (B, N, 3), rgb (B, N, 3), amap (B, N, 6), geo) -> (B, 128, D)

The 128 level-2 centres of the crop's `Geometry` (farthest-point samples, the same geometry
stage 1 uses) each pool their 16 nearest level-1 centres, which each pooled their 16 nearest
points: per point [xyz relative to its centre, rgb, map] -> MLP -> max, twice (PointNet++ set
abstraction), plus an embedding of the centre's position in the crop. The masked transformer
projects these D-wide tokens with its `scene_dim` input (`msq.transformer.Condition.scene`).

The module is an extra of a generator bundle: `module_kind` / `config_dict()` and the factory
registered with `msq.checkpoint.register_module_kind` at import, so `msq.transformer_io` rebuilds
it from config.json without knowing this package.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from affordance.maps import JOINTS
from affordance.model import SetAbstraction
from msq.checkpoint import register_module_kind

KIND = "affordance.tokens"


@dataclass
class TokensConfig:
    width1: int = 64
    dim: int = 128       # token width D (the transformer's scene_dim)


class MapShapeError(ValueError):
    """A map that does not fit the crop it is given with."""


def check_inputs(xyz: Tensor, rgb: Tensor, amap: Tensor) -> None:
    """Shapes and values stage 2 can take, else `MapShapeError` saying what was given."""
    if xyz.dim() != 3 or xyz.shape[-1] != 3:
        raise MapShapeError(f"points: expected (B, N, 3), got {tuple(xyz.shape)}")
    want = (*xyz.shape[:2], len(JOINTS))
    if tuple(amap.shape) != want:
        raise MapShapeError(f"affordance map: expected {want} (a value per crop point for each "
                            f"of the {len(JOINTS)} joints {list(JOINTS)}), got "
                            f"{tuple(amap.shape)}")
    if tuple(rgb.shape) != tuple(xyz.shape):
        raise MapShapeError(f"rgb: expected {tuple(xyz.shape)}, got {tuple(rgb.shape)}")
    if not bool(torch.isfinite(amap).all()) or float(amap.min()) < -1e-4 or \
            float(amap.max()) > 1 + 1e-4:
        raise MapShapeError("affordance map: expected finite values in [0, 1] (a map, not its "
                            "normalised form)")


class AffordanceTokens(nn.Module):
    """The encoder of the module docstring."""

    module_kind = KIND

    def __init__(self, cfg: TokensConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or TokensConfig()
        point_in = 3 + len(JOINTS)
        self.sa1 = SetAbstraction(point_in, self.cfg.width1)
        self.sa2 = SetAbstraction(self.cfg.width1, self.cfg.dim)
        self.pos = nn.Linear(3, self.cfg.dim)
        self.out = nn.LayerNorm(self.cfg.dim)

    def forward(self, xyz: Tensor, rgb: Tensor, amap: Tensor, geo: dict[str, Tensor]) -> Tensor:
        """(B, N, 3) crop-frame points, (B, N, 3) colours in [0, 1], (B, N, 6) map in [0, 1],
        `Geometry.tensors()` -> (B, 128, dim) tokens."""
        check_inputs(xyz, rgb, amap)
        xyz1, f1 = self.sa1(xyz, torch.cat([rgb, amap], -1), geo["centres1"], geo["groups1"])
        xyz2, tokens = self.sa2(xyz1, f1, geo["centres2"], geo["groups2"])
        return self.out(tokens + self.pos(xyz2))

    def config_dict(self) -> dict:
        return asdict(self.cfg)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


register_module_kind(KIND, lambda config: AffordanceTokens(TokensConfig(**config)))
