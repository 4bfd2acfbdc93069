"""The AlexNet-shaped trunk shared by CNN1 and CNN2 (sec. 3.2), in two sizes.

``paper``: the layers of sec. 3.2 for a 227 x 227 x 5 spherical histogram: conv 96 k11 s4
-> ReLU -> LRN(5) -> maxpool 3 s2 -> conv 256 k5 (2 groups, so each kernel is 5 x 5 x 48 as
the paper says) -> ReLU -> LRN(5) -> maxpool 3 s2 -> conv 384 k3 -> conv 384 k3 -> conv 256 k3
-> maxpool -> FC1 -> FC2.

``small``: the same structure scaled to a 64 x 64 x 5 input (conv1 k7 s3 instead of k11 s4,
so the maps run 64 -> 21 -> 10 -> 5 -> 3 as the paper's run 227 -> 55 -> 27 -> 13 -> 6) with a
quarter of the paper's channels, so it trains on a 2-core CPU in minutes.

Longitude (the last axis of a spatial histogram) is periodic: ``longitude_padding="circular"``
pads the convolutions' columns with the columns from the other side, so that the feature maps
roll with the input (exactly where the width and the roll are multiples of the strides)
instead of the performer being cut at the 0 / 2 pi seam; rows (latitude) are always zero-padded. ``"zeros"``
is the usual AlexNet padding. DFT histograms' last axis is frequency, not longitude: a trunk
built for ``representation="dft"`` keeps zero padding whatever ``longitude_padding`` says.

``AlexNetTrunk`` is the descriptor network ``conf/model/*.yaml`` names (``network._target_``);
the contract every such network honours is ``mvvbench.models.network``'s.

The two fixed pools use ``ceil_mode``, which changes nothing at the paper's sizes (55 -> 27
-> 13) and keeps narrow inputs (a DFT histogram of a small N) from collapsing to nothing.

The last max pool is adaptive (``AdaptiveMaxPool2d(pool_grid)``): at the paper's 13 x 13 map
it picks exactly the windows of a 3 x 3 stride-2 pool, and it lets the trunk take rectangular
inputs such as DFT histograms ``(5, N, N // 2 + 1)`` and other N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import get_args

import torch
import torch.nn.functional as F
from torch import nn

from mvvbench.models.augment import Representation

DESCRIPTOR_LAYERS: tuple[str, ...] = ("fc1", "fc2")
NORMS: tuple[str, ...] = ("lrn", "batch")
LONGITUDE_PADDINGS: tuple[str, ...] = ("zeros", "circular")


@dataclass(frozen=True)
class TrunkSpec:
    """The shape of an AlexNet-style trunk.

    Attributes:
        conv_widths: output channels of conv1..conv5.
        conv1_kernel, conv1_stride, conv1_padding: the first convolution (pixels).
        conv2_groups: groups of conv2 (the paper's 5 x 5 x 48 kernels are 2 groups of 96 inputs).
        pool_grid: output side of the adaptive max pool before FC1.
        nominal_input: the square input side this size is designed for (bins).
    """

    conv_widths: tuple[int, int, int, int, int]
    conv1_kernel: int
    conv1_stride: int
    conv1_padding: int
    conv2_groups: int
    pool_grid: int
    nominal_input: int


ARCHS: dict[str, TrunkSpec] = {
    "paper": TrunkSpec((96, 256, 384, 384, 256), 11, 4, 0, 2, 6, 227),
    "small": TrunkSpec((24, 64, 96, 96, 64), 7, 3, 2, 1, 3, 64),
}


def trunk_spec(arch: str, conv_widths: Sequence[int] | None = None) -> TrunkSpec:
    """The named size, with its conv widths replaced by ``conv_widths`` when given."""
    if arch not in ARCHS:
        raise ValueError(f"unknown trunk arch {arch!r}; expected one of {sorted(ARCHS)}")
    spec = ARCHS[arch]
    if conv_widths is None:
        return spec
    widths = tuple(int(w) for w in conv_widths)
    if len(widths) != 5 or min(widths) < 1:
        raise ValueError(f"expected 5 positive conv widths, got {list(conv_widths)}")
    if widths[0] % spec.conv2_groups or widths[1] % spec.conv2_groups:
        raise ValueError(f"conv1 and conv2 widths {widths[:2]} must be divisible by conv2_groups={spec.conv2_groups}")
    return replace(spec, conv_widths=widths)


def _lrn() -> nn.LocalResponseNorm:
    # Krizhevsky et al.'s constants (size 5, alpha 1e-4, beta 0.75, k 2).
    return nn.LocalResponseNorm(size=5, alpha=1e-4, beta=0.75, k=2.0)


class LongitudeCircularConv2d(nn.Conv2d):
    """A ``Conv2d`` whose padding wraps around the last axis (longitude) and is zero along rows."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pad_rows, pad_columns = self.padding  # type: ignore[misc]
        x = F.pad(x, (pad_columns, pad_columns, 0, 0), mode="circular")
        return F.conv2d(x, self.weight, self.bias, self.stride, (pad_rows, 0), self.dilation, self.groups)


def _conv_block(norm: str, longitude_padding: str, in_channels: int, out_channels: int, kernel: int, **conv: int) -> list[nn.Module]:
    """conv -> ReLU (``lrn``: the paper's, LRN placed by the caller) or conv -> BatchNorm -> ReLU."""
    conv_class = LongitudeCircularConv2d if longitude_padding == "circular" else nn.Conv2d
    if norm == "batch":
        return [conv_class(in_channels, out_channels, kernel, bias=False, **conv), nn.BatchNorm2d(out_channels), nn.ReLU(inplace=True)]
    return [conv_class(in_channels, out_channels, kernel, **conv), nn.ReLU(inplace=True)]


class AlexNetTrunk(nn.Module):
    """Convolutions, pools and the two fully connected layers of CNN1/CNN2.

    Args:
        in_channels: histogram shells (5).
        representation: ``spatial`` or ``dft`` histograms (DFT: zero padding, see the module docstring).
        fc_width: width of FC1 and FC2 (1024 or 4096 in the paper).
        arch: ``"small"`` or ``"paper"`` (see the module docstring).
        conv_widths: the five conv widths, or None for the arch's own.
        dropout: dropout probability before FC1 and before FC2 (training only).
        norm: ``lrn`` (the paper's: LRN after conv1 and conv2) or ``batch`` (batch norm after
            every convolution, no LRN; trains faster and further on small data and CPUs).
        longitude_padding: ``zeros`` or ``circular`` for spatial histograms (see the module docstring).

    ``forward(x)`` takes ``(B, in_channels, H, W)`` float32 and returns FC2's activations
    ``(B, fc_width)`` (after its ReLU); ``layers(x)`` returns both FC activations by name.
    """

    def __init__(
        self,
        in_channels: int,
        *,
        representation: Representation,
        fc_width: int,
        arch: str,
        conv_widths: Sequence[int] | None,
        dropout: float,
        norm: str,
        longitude_padding: str,
    ) -> None:
        super().__init__()
        if fc_width < 1:
            raise ValueError(f"fc_width must be positive, got {fc_width}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        if norm not in NORMS:
            raise ValueError(f"unknown norm {norm!r}; expected one of {NORMS}")
        if longitude_padding not in LONGITUDE_PADDINGS:
            raise ValueError(f"unknown longitude_padding {longitude_padding!r}; expected one of {LONGITUDE_PADDINGS}")
        if representation not in get_args(Representation):
            raise ValueError(f"unknown representation {representation!r}; expected one of {get_args(Representation)}")
        if representation == "dft":
            longitude_padding = "zeros"
        self.spec = spec = trunk_spec(arch, conv_widths)
        self.arch, self.in_channels, self.fc_width = arch, in_channels, fc_width
        self.norm, self.longitude_padding = norm, longitude_padding
        c1, c2, c3, c4, c5 = spec.conv_widths
        lrn = [_lrn()] if norm == "lrn" else []
        block = (norm, longitude_padding)
        self.features = nn.Sequential(
            *_conv_block(*block, in_channels, c1, spec.conv1_kernel, stride=spec.conv1_stride, padding=spec.conv1_padding),
            *lrn,
            nn.MaxPool2d(3, stride=2, ceil_mode=True),
            *_conv_block(*block, c1, c2, 5, padding=2, groups=spec.conv2_groups),
            *lrn,
            nn.MaxPool2d(3, stride=2, ceil_mode=True),
            *_conv_block(*block, c2, c3, 3, padding=1),
            *_conv_block(*block, c3, c4, 3, padding=1),
            *_conv_block(*block, c4, c5, 3, padding=1),
            nn.AdaptiveMaxPool2d(spec.pool_grid),
        )
        self.fc1 = nn.Sequential(nn.Dropout(dropout), nn.Linear(c5 * spec.pool_grid**2, fc_width), nn.ReLU(inplace=True))
        self.fc2 = nn.Sequential(nn.Dropout(dropout), nn.Linear(fc_width, fc_width), nn.ReLU(inplace=True))
        # He initialisation: PyTorch's default (uniform, a = sqrt(5)) shrinks the signal through
        # this ReLU/LRN stack so much that even a handful of samples takes hundreds of steps to fit.
        for module in self.modules():
            if isinstance(module, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(module.weight, nonlinearity="relu")
                if module.bias is not None:
                    nn.init.zeros_(module.bias)

    def min_input_size(self) -> int:
        """The smallest input side (bins) the two fixed 3 x 3 stride-2 pools accept."""
        s = self.spec
        # conv1 output must be >= 4 so that pool1 -> >= 2 feeds pool2 (conv2 keeps the size).
        return (4 - 1) * s.conv1_stride + s.conv1_kernel - 2 * s.conv1_padding

    def _check_input(self, x: torch.Tensor) -> None:
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"expected histograms (B, {self.in_channels}, H, W), got {tuple(x.shape)}")
        if min(x.shape[-2:]) < self.min_input_size():
            raise ValueError(
                f"histogram of {tuple(x.shape[-2:])} bins is too small for the {self.arch!r} trunk "
                f"(each side needs >= {self.min_input_size()} bins)"
            )

    def layers(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """FC activations by name: ``{"fc1": (B, fc_width), "fc2": (B, fc_width)}``, after ReLU."""
        self._check_input(x)
        fc1 = self.fc1(torch.flatten(self.features(x), 1))
        return {"fc1": fc1, "fc2": self.fc2(fc1)}

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)["fc2"]
