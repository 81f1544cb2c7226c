"""GraspNet: a CNN backbone (the Grasping Features) and a fully connected cascade (FCC) head that
predicts an S x S grid of grasp tuples [x, y, theta, C] (paper, section 3).

Images are channel-first ``(N, 4, H, W)`` here; pixel ``(u, v)`` falls in cell ``(floor(v * S / H),
floor(u * S / W))`` with relative position in ``[0, 1)^2`` (the other conventions: :mod:`grasp_env.conventions`).
:func:`preprocess_rgbd` is the one input normalisation of training and evaluation. The grid, the normalisation
and the settings' reasons: docs/design/network.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from grasp_env.config import build
from grasp_env.conventions import near_grasps, wrap_angle
from grasp_env.validate import check_choice, check_float, check_int, is_int, message

THETA_ENCODINGS = ("direct", "cos_sin")
HEADS = ("fcc", "conv")
RGB_MEAN = 0.5
RGB_STD = 0.25
DEFAULT_DEPTH_SCALE = 0.05


@dataclass(frozen=True)
class GraspNetConfig:
    """Architecture of a :class:`GraspNet`.

    :param image_size: input ``(H, W)`` in pixels.
    :param grid_size: ``S``, the number of cells along each image side.
    :param channels: output channels of the strided 3x3 conv blocks (each halves the resolution).
    :param fcc_hidden: widths of the hidden layers of the FCC head.
    :param theta_encoding: ``"cos_sin"`` (predict ``cos 2theta, sin 2theta``, symmetric under
        ``theta + pi``; the default, docs/design/network.md) or ``"direct"`` (the paper's direct regression of
        theta).
    :param dropout: dropout probability before each FCC layer.
    :param depth_scale: metres of height that map to 1 in the depth channel.
    :param head: ``"fcc"`` (the paper's fully connected cascade over the flattened Grasping Features) or
        ``"conv"`` (dilated 3x3 convolutions over the feature map, the same weights for every cell, then a
        1x1 convolution to the cell outputs; the grid is then the feature map: ``grid_size`` must equal its side).
    :param conv_width: channels of the conv head's layers.
    :param conv_dilations: one 3x3 layer of the conv head per entry, with that dilation (its receptive field
        grows by ``2 * dilation`` cells per layer).
    :param angle_bins: 0: each cell regresses one angle and one confidence (the paper). ``B > 0``: each cell
        predicts one confidence per angle bin (``B`` equal bins of the grasp angle's half turn, the angle being
        the bin's centre), so a confidence is the success of the grasp it ranks rather than the cell's success
        averaged over the angles the collector drew (Pinto and Gupta, 2016); ``theta_encoding`` is then unused.
    :param angle_harmonics: with angle bins, 0: each bin's confidence is an output of its own. ``K > 0``: each
        cell predicts the coefficients of a Fourier series of the confidence's logit in ``2 theta`` up to order
        ``K`` (``2K + 1`` outputs), read at the bins' centres: every trial then informs the confidence at every
        angle of its cell, smoothly, instead of its own bin's only.
    """

    image_size: tuple[int, int] = (128, 128)
    grid_size: int = 8
    channels: tuple[int, ...] = (16, 32, 64, 32)
    fcc_hidden: tuple[int, ...] = (256,)
    theta_encoding: str = "cos_sin"
    dropout: float = 0.0
    depth_scale: float = DEFAULT_DEPTH_SCALE
    head: str = "fcc"
    conv_width: int = 64
    conv_dilations: tuple[int, ...] = (1, 2, 4, 8)
    angle_bins: int = 0
    angle_harmonics: int = 0
    in_channels: int = field(default=4, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "image_size", tuple(int(s) for s in self.image_size))
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        object.__setattr__(self, "fcc_hidden", tuple(int(c) for c in self.fcc_hidden))
        object.__setattr__(self, "conv_dilations", tuple(int(d) for d in self.conv_dilations))
        if len(self.image_size) != 2 or min(self.image_size) < 1:
            raise ValueError(f"image_size must be (H, W) with positive sides, got {self.image_size}")
        if self.grid_size < 1:
            raise ValueError(f"grid_size must be >= 1, got {self.grid_size}")
        if not self.channels or min(self.channels) < 1:
            raise ValueError(f"channels must be a non-empty list of positive ints, got {self.channels}")
        if any(c < 1 for c in self.fcc_hidden):
            raise ValueError(f"fcc_hidden widths must be positive, got {self.fcc_hidden}")
        check_choice("theta_encoding", self.theta_encoding, THETA_ENCODINGS)
        check_float("dropout", self.dropout, 0, 1, exclusive_maximum=True)
        if not self.depth_scale > 0.0:
            raise ValueError(f"depth_scale must be > 0 metres, got {self.depth_scale}")
        downsample = 2 ** len(self.channels)
        if any(s < downsample for s in self.image_size):
            raise ValueError(
                f"image_size {self.image_size} is too small for {len(self.channels)} stride-2 blocks "
                f"(needs >= {downsample} pixels per side)"
            )
        check_choice("head", self.head, HEADS)
        if self.conv_width < 1 or any(d < 1 for d in self.conv_dilations):
            raise ValueError(
                f"conv_width and conv_dilations must be positive, got {self.conv_width}, {self.conv_dilations}"
            )
        if self.head == "conv" and self.feature_size != (self.grid_size, self.grid_size):
            raise ValueError(
                f"the conv head predicts one cell per feature-map position: grid_size {self.grid_size} "
                f"must equal the feature map {self.feature_size} of {len(self.channels)} stride-2 blocks "
                f"on {self.image_size} images"
            )
        if not is_int(self.angle_bins) or self.angle_bins < 0 or self.angle_bins % 2:
            raise ValueError(
                message(
                    "angle_bins",
                    "0 or an even int >= 2 (a quarter turn shifts the bins by angle_bins / 2)",
                    self.angle_bins,
                )
            )
        check_int("angle_harmonics", self.angle_harmonics, 0)
        if self.angle_harmonics and not self.angle_bins:
            raise ValueError(
                message("angle_harmonics", "0 without angle_bins (harmonics of the angle bins)", self.angle_harmonics)
            )

    @property
    def feature_size(self) -> tuple[int, int]:
        """``(h, w)`` of the Grasping Features map (each stride-2 block halves a side, rounding up)."""
        height, width = self.image_size
        for _ in self.channels:
            height, width = (height + 1) // 2, (width + 1) // 2
        return height, width

    @property
    def outputs_per_cell(self) -> int:
        """Channels per cell: x, y, then the theta encoding (1 or 2 values) and C, or one C per angle bin."""
        if self.angle_bins:
            return 2 + self.angle_bins
        return 4 if self.theta_encoding == "direct" else 5

    @property
    def head_outputs(self) -> int:
        """Channels per cell that the head computes (the Fourier coefficients, with ``angle_harmonics``)."""
        return 2 + 2 * self.angle_harmonics + 1 if self.angle_harmonics else self.outputs_per_cell

    def harmonic_basis(self) -> np.ndarray:
        """``(2K + 1, angle_bins)``: ``1, cos 2k theta_b, sin 2k theta_b`` (k = 1..K) at the bin centres."""
        theta = self.bin_centres()
        rows = [np.ones_like(theta)]
        for k in range(1, self.angle_harmonics + 1):
            rows += [np.cos(2 * k * theta), np.sin(2 * k * theta)]
        return np.stack(rows)

    @property
    def angle_bin_width(self) -> float:
        """Radians per angle bin (``pi / angle_bins``)."""
        if not self.angle_bins:
            raise ValueError("this configuration has no angle bins (angle_bins = 0)")
        return math.pi / self.angle_bins

    def bin_centres(self) -> np.ndarray:
        """The angle of each bin, ``(angle_bins,)``: bin ``b`` holds the canonical angles in
        ``[-pi/2 + b w, -pi/2 + (b + 1) w)`` (modulo pi) and proposes its centre."""
        return -math.pi / 2 + (np.arange(self.angle_bins) + 0.5) * self.angle_bin_width

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (lists, no tuples) for YAML and checkpoints."""
        out = asdict(self)
        out.pop("in_channels")
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> GraspNetConfig:
        """Build from a dict (a config's ``model`` section, a checkpoint's ``model_config``) with
        :func:`grasp_env.config.build`: unknown keys and mistyped values are refused."""
        return build(cls, values, "model")


# --------------------------------------------------------------------------------------------
# Input preprocessing
# --------------------------------------------------------------------------------------------


def preprocess_rgbd(
    rgb: np.ndarray | torch.Tensor,
    depth: np.ndarray | torch.Tensor,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
) -> torch.Tensor:
    """Turn uint8 RGB ``(H, W, 3)`` or ``(N, H, W, 3)`` and metric depth ``(H, W)`` or ``(N, H, W)``
    (float, metres) into the network input ``(N, 4, H, W)`` float32: RGB as ``(rgb / 255 - 0.5) / 0.25``, depth
    as the height above the image's median depth (the table), ``(median(depth) - depth) / depth_scale``.

    :raises TypeError: RGB not uint8, or depth not floating point.
    :raises ValueError: wrong shapes, non-finite depth, or ``depth_scale <= 0``.
    """
    rgb_t = torch.as_tensor(rgb)
    depth_t = torch.as_tensor(depth)
    if rgb_t.dtype != torch.uint8:
        raise TypeError(f"rgb must be uint8, got {rgb_t.dtype}")
    if not torch.is_floating_point(depth_t):
        raise TypeError(f"depth must be float metres, got {depth_t.dtype}")
    if rgb_t.ndim == 3:
        rgb_t = rgb_t[None]
    if depth_t.ndim == 2:
        depth_t = depth_t[None]
    if rgb_t.ndim != 4 or rgb_t.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (H, W, 3) or (N, H, W, 3), got {tuple(rgb_t.shape)}")
    if depth_t.shape != rgb_t.shape[:-1]:
        raise ValueError(f"depth shape {tuple(depth_t.shape)} does not match rgb shape {tuple(rgb_t.shape)}")
    if not bool(torch.isfinite(depth_t).all()):
        raise ValueError("depth contains non-finite values; expected metric depth everywhere")
    if not depth_scale > 0.0:
        raise ValueError(f"depth_scale must be > 0 metres, got {depth_scale}")
    colour = (rgb_t.permute(0, 3, 1, 2).to(torch.float32) / 255.0 - RGB_MEAN) / RGB_STD
    depth_f = depth_t.to(torch.float32)
    table = depth_f.flatten(1).median(dim=1).values[:, None, None]
    height = (table - depth_f) / depth_scale
    return torch.cat([colour, height[:, None]], dim=1).contiguous()


# --------------------------------------------------------------------------------------------
# Grid geometry
# --------------------------------------------------------------------------------------------


def pixel_to_cell(
    pixels: np.ndarray, image_size: tuple[int, int], grid_size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map continuous pixels ``(M, 2)`` (u, v) to ``(row, col)`` int64 arrays and relative
    positions ``(M, 2)`` (x, y) in ``[0, 1)``. The far image edges ``u = W`` and ``v = H`` (which the
    store allows) belong to the last column and row, with relative position 1. Pixels outside
    ``[0, W] x [0, H]`` raise ValueError."""
    pixels = np.asarray(pixels, dtype=np.float64)
    if pixels.ndim != 2 or pixels.shape[1] != 2:
        raise ValueError(f"pixels must have shape (M, 2), got {pixels.shape}")
    height, width = image_size
    u, v = pixels[:, 0], pixels[:, 1]
    outside = ~((u >= 0) & (u <= width) & (v >= 0) & (v <= height))
    if outside.any():
        raise ValueError(f"pixels {pixels[outside][:3].tolist()} lie outside the image [0, {width}] x [0, {height}]")
    gu, gv = u * grid_size / width, v * grid_size / height
    col = np.minimum(np.floor(gu), grid_size - 1).astype(np.int64)
    row = np.minimum(np.floor(gv), grid_size - 1).astype(np.int64)
    rel = np.stack([gu - col, gv - row], axis=1)
    return row, col, rel


def angle_bin_of(thetas: np.ndarray, angle_bins: int) -> np.ndarray:
    """The angle bin (int64, ``0 .. angle_bins - 1``) of each grasp angle (radians, any value; ``theta`` and
    ``theta + pi`` share a bin), for the bins of :meth:`GraspNetConfig.bin_centres`."""
    if angle_bins < 1:
        raise ValueError(f"angle_bins must be >= 1, got {angle_bins}")
    shifted = np.mod(np.asarray(thetas, dtype=np.float64) + math.pi / 2, math.pi)
    return np.minimum(np.floor(shifted / (math.pi / angle_bins)), angle_bins - 1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# The network
# --------------------------------------------------------------------------------------------


class Backbone(nn.Sequential):
    """The CNN: strided 3x3 conv + BatchNorm + ReLU blocks. Its output is the Grasping Features,
    a ``(N, channels[-1], H / 2^k, W / 2^k)`` map."""

    def __init__(self, config: GraspNetConfig) -> None:
        layers: list[nn.Module] = []
        previous = config.in_channels
        for width in config.channels:
            layers += [
                nn.Conv2d(previous, width, kernel_size=3, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(width),
                nn.ReLU(inplace=True),
            ]
            previous = width
        super().__init__(*layers)
        self.config = config

    @property
    def output_shape(self) -> tuple[int, int, int]:
        """``(C, h, w)`` of the feature map for the configured image size."""
        return (self.config.channels[-1], *self.config.feature_size)


class FCCHead(nn.Sequential):
    """The fully connected cascade: flattened Grasping Features -> ``S * S * K`` cell outputs."""

    def __init__(self, config: GraspNetConfig, feature_shape: tuple[int, int, int]) -> None:
        layers: list[nn.Module] = [nn.Flatten()]
        previous = int(np.prod(feature_shape))
        for width in config.fcc_hidden:
            if config.dropout > 0:
                layers.append(nn.Dropout(config.dropout))
            layers += [nn.Linear(previous, width), nn.ReLU(inplace=True)]
            previous = width
        if config.dropout > 0:
            layers.append(nn.Dropout(config.dropout))
        layers.append(nn.Linear(previous, config.grid_size**2 * config.head_outputs))
        super().__init__(*layers)


class ConvHead(nn.Module):
    """A fully convolutional head: dilated 3x3 conv + BatchNorm + ReLU layers over the Grasping Features, then a
    1x1 convolution to the cell outputs; the same weights score every cell. Returns ``(N, h * w * K)`` in the
    FCC's layout (row-major cells, K outputs each)."""

    def __init__(self, config: GraspNetConfig, feature_shape: tuple[int, int, int]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        previous = feature_shape[0]
        for dilation in config.conv_dilations:
            layers += [
                nn.Conv2d(previous, config.conv_width, 3, padding=dilation, dilation=dilation, bias=False),
                nn.BatchNorm2d(config.conv_width),
                nn.ReLU(inplace=True),
            ]
            previous = config.conv_width
        layers.append(nn.Conv2d(previous, config.head_outputs, 1))
        self.layers = nn.Sequential(*layers)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        out = self.layers(features)
        return out.permute(0, 2, 3, 1).reshape(len(out), -1)


@dataclass(frozen=True)
class GraspProposal:
    """One cell's grasp: pixel ``(u, v)``, ``theta`` in ``(-pi, pi]``, confidence in [0, 1]."""

    u: float
    v: float
    theta: float
    confidence: float
    row: int
    col: int
    angle_bin: int = -1  # the angle bin of a binned network, -1 without bins


@dataclass
class GridPrediction:
    """Decoded grid, tensors of shape ``(N, S, S)``: pixel u, v, theta in ``(-pi, pi]``, confidence; for a
    network with ``B`` angle bins ``(N, S, S, B)``, one candidate per cell and bin."""

    u: torch.Tensor
    v: torch.Tensor
    theta: torch.Tensor
    confidence: torch.Tensor


class GraspNet(nn.Module):
    """CNN backbone (``self.backbone``) -> Grasping Features -> FCC head (``self.head``) -> grid.

    ``forward`` returns ``(N, S, S, K)``: per cell ``x, y`` (sigmoid, relative to the cell), the theta
    encoding (linear: ``theta`` for ``"direct"``; ``cos 2theta, sin 2theta`` for ``"cos_sin"``) and
    ``C`` (sigmoid), in that order.
    """

    def __init__(self, config: GraspNetConfig | None = None) -> None:
        super().__init__()
        self.config = config or GraspNetConfig()
        self.backbone = Backbone(self.config)
        head = FCCHead if self.config.head == "fcc" else ConvHead
        self.head = head(self.config, self.backbone.output_shape)
        if self.config.angle_harmonics:
            self.register_buffer(
                "harmonic_basis", torch.as_tensor(self.config.harmonic_basis(), dtype=torch.float32), persistent=False
            )

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """The Grasping Features ``(N, C, h, w)`` of normalised images ``(N, 4, H, W)``."""
        self._check_input(images)
        return self.backbone(images)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        self._check_input(images)
        return self.head_forward(self.backbone(images))

    def head_forward(self, features: torch.Tensor) -> torch.Tensor:
        """Cell outputs ``(N, S, S, K)`` from Grasping Features."""
        s, k = self.config.grid_size, self.config.head_outputs
        raw = self.head(features).view(-1, s, s, k)
        if self.config.angle_harmonics:
            raw = torch.cat([raw[..., :2], raw[..., 2:] @ self.harmonic_basis], dim=-1)
        if self.config.angle_bins:
            return torch.sigmoid(raw)
        xy = torch.sigmoid(raw[..., :2])
        theta = raw[..., 2:-1]
        confidence = torch.sigmoid(raw[..., -1:])
        return torch.cat([xy, theta, confidence], dim=-1)

    def preprocess(self, rgb: np.ndarray | torch.Tensor, depth: np.ndarray | torch.Tensor) -> torch.Tensor:
        """:func:`preprocess_rgbd` with this network's depth scale, on this network's device."""
        return preprocess_rgbd(rgb, depth, self.config.depth_scale).to(self._device())

    @torch.no_grad()
    def predict(self, images: torch.Tensor, symmetries: bool = False) -> GridPrediction:
        """Decoded grid for normalised images, computed in eval mode (the mode is restored). With
        ``symmetries`` (test-time augmentation), the average of the predictions on the 8 quarter turns and
        mirror images of each square image, mapped back to the original image (:func:`dihedral_prediction`)."""
        was_training = self.training
        self.eval()
        try:
            images = images.to(self._device())
            if symmetries:
                return dihedral_prediction(lambda x: decode_grid(self(x), self.config), images, self.config)
            grid = self(images)
        finally:
            self.train(was_training)
        return decode_grid(grid, self.config)

    def propose(
        self,
        images: torch.Tensor,
        top_k: int | None = None,
        symmetries: bool = False,
        min_distance_px: float = 0.0,
        min_angle: float = math.inf,
    ) -> list[list[GraspProposal]]:
        """Per image, all candidate grasps (or the ``top_k`` best) sorted by decreasing confidence; see
        :meth:`predict` for ``symmetries`` and :func:`prediction_to_proposals` for ``min_distance_px`` and
        ``min_angle``."""
        return prediction_to_proposals(self.predict(images, symmetries), top_k, min_distance_px, min_angle)

    def propose_rgbd(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        top_k: int | None = None,
        symmetries: bool = False,
        min_distance_px: float = 0.0,
        min_angle: float = math.inf,
    ) -> list[list[GraspProposal]]:
        """:meth:`propose` from uint8 RGB and metric depth (one image or a batch)."""
        return self.propose(self.preprocess(rgb, depth), top_k, symmetries, min_distance_px, min_angle)

    def _device(self) -> torch.device:
        return next(self.parameters()).device

    def _check_input(self, images: torch.Tensor) -> None:
        expected = (self.config.in_channels, *self.config.image_size)
        if images.ndim != 4 or tuple(images.shape[1:]) != expected:
            raise ValueError(f"images must have shape (N, {', '.join(map(str, expected))}), got {tuple(images.shape)}")


def decode_grid(grid: torch.Tensor, config: GraspNetConfig) -> GridPrediction:
    """Convert network output ``(N, S, S, K)`` into pixels, angles in ``(-pi, pi]`` and confidences."""
    n, s = grid.shape[0], config.grid_size
    if tuple(grid.shape[1:]) != (s, s, config.outputs_per_cell):
        raise ValueError(f"grid must have shape (N, {s}, {s}, {config.outputs_per_cell}), got {tuple(grid.shape)}")
    height, width = config.image_size
    cells = torch.arange(s, device=grid.device, dtype=grid.dtype)
    u = (cells[None, None, :] + grid[..., 0]) * (width / s)
    v = (cells[None, :, None] + grid[..., 1]) * (height / s)
    if config.angle_bins:
        b = config.angle_bins
        theta = torch.as_tensor(config.bin_centres(), dtype=grid.dtype, device=grid.device).expand(n, s, s, b)
        return GridPrediction(
            u=u[..., None].expand(n, s, s, b), v=v[..., None].expand(n, s, s, b), theta=theta, confidence=grid[..., 2:]
        )
    if config.theta_encoding == "direct":
        theta = wrap_angle(grid[..., 2])
    else:
        theta = torch.atan2(grid[..., 3], grid[..., 2]) / 2
    return GridPrediction(u=u.expand(n, s, s), v=v.expand(n, s, s), theta=theta, confidence=grid[..., -1])


def prediction_to_proposals(
    prediction: GridPrediction, top_k: int | None = None, min_distance_px: float = 0.0, min_angle: float = math.inf
) -> list[list[GraspProposal]]:
    """Per image, the candidates (cells, or cells and angle bins) as :class:`GraspProposal` sorted by decreasing
    confidence. With ``min_distance_px > 0`` a candidate is left out when a better one already listed lies closer
    than that (in pixels) and, if ``min_angle`` (radians) is given, also turns the jaws by less than that: the
    first few proposals are then distinct grasps to try, not one grasp seen by neighbouring cells or bins."""
    if top_k is not None and top_k < 1:
        raise ValueError(f"top_k must be >= 1 or None, got {top_k}")
    if not min_distance_px >= 0.0 or not min_angle > 0.0:
        raise ValueError(f"min_distance_px must be >= 0 and min_angle > 0, got {min_distance_px} and {min_angle}")
    n, s = prediction.confidence.shape[:2]
    bins = prediction.confidence.shape[3] if prediction.confidence.ndim == 4 else 0
    fields = [
        t.detach().cpu().reshape(n, -1).numpy()
        for t in (prediction.u, prediction.v, prediction.theta, prediction.confidence)
    ]
    per_cell = max(bins, 1)
    proposals = []
    for i in range(n):
        order = np.argsort(-fields[3][i], kind="stable")
        if min_distance_px > 0:
            order = _distinct_grasps(order, fields[0][i], fields[1][i], fields[2][i], min_distance_px, min_angle, top_k)
        proposals.append(
            [
                GraspProposal(
                    u=float(fields[0][i, j]),
                    v=float(fields[1][i, j]),
                    theta=float(fields[2][i, j]),
                    confidence=float(fields[3][i, j]),
                    row=int(j // per_cell // s),
                    col=int(j // per_cell % s),
                    angle_bin=int(j % per_cell) if bins else -1,
                )
                for j in order[:top_k]
            ]
        )
    return proposals


def _distinct_grasps(
    order: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    theta: np.ndarray,
    min_distance: float,
    min_angle: float,
    top_k: int | None,
) -> np.ndarray:
    """The candidates of ``order`` (best first) that are no near copy (closer than ``min_distance`` pixels and
    turned by less than ``min_angle``) of one kept before them, up to ``top_k`` of them."""
    pixels = np.stack([u, v], axis=-1)
    kept: list[int] = []
    for j in order:
        if not near_grasps(pixels[j], theta[j], pixels[kept], theta[kept], min_distance, min_angle)[0]:
            kept.append(int(j))
            if top_k is not None and len(kept) == top_k:
                break
    return np.array(kept, dtype=np.int64)


def dihedral_prediction(predict: Any, images: torch.Tensor, config: GraspNetConfig) -> GridPrediction:
    """Test-time augmentation over the 8 symmetries of a square image: ``predict`` (images -> GridPrediction) runs
    on each mirror image and quarter turn (as :func:`learners.model.data.mirror` then
    :func:`learners.model.data.rotate90`), and each prediction is mapped back to the original image: the cells
    moved back, the pixels and angles transformed back, the angle bins permuted. The confidences are averaged, and
    so are the pixels and the angles (as ``cos 2theta, sin 2theta``; the bins' angles are their centres)."""
    height, width = config.image_size
    if height != width or config.grid_size * (height // config.grid_size) != height:
        raise ValueError(
            f"the symmetries need a square image that the grid divides, got {config.image_size} "
            f"and a {config.grid_size} x {config.grid_size} grid"
        )
    bins = config.angle_bins
    total: dict[str, torch.Tensor] = {}
    for flip in (False, True):
        for k in range(4):
            x = torch.flip(images, dims=(-1,)) if flip else images
            p = predict(torch.rot90(x, k, dims=(-2, -1)))
            # the cells back where they were: undo the turn, then the mirror (grid dims 1, 2 are the image's)
            back = [torch.rot90(t, -k, dims=(1, 2)) for t in (p.u, p.v, p.theta, p.confidence)]
            if flip:
                back = [torch.flip(t, dims=(2,)) for t in back]
            u, v, theta, confidence = back
            for _ in range(k):  # one turn mapped (u, v) -> (v, N - u) and theta -> theta - pi/2
                u, v = width - v, u
                theta = theta + math.pi / 2
            if flip:
                u, theta = width - u, math.pi - theta
            if bins:
                index = (torch.arange(bins) if not flip else bins - 1 - torch.arange(bins)) - k * (bins // 2)
                confidence = confidence[..., index % bins]
            parts = {"u": u, "v": v, "cos": torch.cos(2 * theta), "sin": torch.sin(2 * theta), "c": confidence}
            for key, value in parts.items():
                total[key] = total.get(key, 0) + value / 8
    theta = torch.atan2(total["sin"], total["cos"]) / 2
    if bins:
        theta = torch.as_tensor(config.bin_centres(), dtype=total["c"].dtype).expand_as(total["c"]).clone()
    return GridPrediction(u=total["u"], v=total["v"], theta=theta, confidence=total["c"])


def proposals_to_actions(proposals: Sequence[GraspProposal], image_size: tuple[int, int]) -> np.ndarray:
    """Normalised env actions ``(k, 3)`` float32 ``[2u/W - 1, 2v/H - 1, theta/pi]`` in the given order."""
    height, width = image_size
    actions = np.array(
        [[2 * p.u / width - 1, 2 * p.v / height - 1, p.theta / math.pi] for p in proposals], dtype=np.float32
    ).reshape(-1, 3)
    if actions.size and (np.abs(actions) > 1.0 + 1e-6).any():
        raise ValueError(f"proposals fall outside the image {width} x {height}: {actions[np.abs(actions).max(1) > 1]}")
    return actions
