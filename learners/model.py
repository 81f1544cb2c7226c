"""GraspNet: a CNN backbone (the Grasping Features) and a fully connected cascade (FCC) head that
predicts an S x S grid of grasp tuples [x, y, theta, C] (paper, section 3).

Conventions (shared with the env and the store; the pixel, angle and action ones are written out in
:mod:`grasp_env.conventions`, the one home of each):

* Images are channel-last ``(H, W, C)`` outside torch and channel-first ``(N, 4, H, W)`` inside.
* Pixel coordinates are continuous ``(u, v)``: ``u`` along the width, ``v`` along the height.
* The grid has ``S x S`` cells over the image. A pixel ``(u, v)`` falls in the cell
  ``(row, col) = (floor(v * S / H), floor(u * S / W))``; its position relative to the cell is
  ``x = u * S / W - col`` and ``y = v * S / H - row``, both in ``[0, 1)``.
* ``theta`` is the image-plane angle of the jaw-closing axis from ``+u`` towards ``+v``; a two-jaw
  gripper is symmetric, so ``theta`` and ``theta + pi`` are the same grasp.
* The env action is ``[2u/W - 1, 2v/H - 1, theta/pi]``.

Image normalisation (:func:`preprocess_rgbd`, used by training and by the evaluation alike): RGB is
mapped to ``(rgb / 255 - 0.5) / 0.25``; the depth channel becomes a height above the table,
``(median(depth) - depth) / depth_scale``, where the per-image median is the table level (the table
fills most of a top-down image) and ``depth_scale`` defaults to 0.05 m, so a 5 cm tall object reads 1.
"""

from __future__ import annotations

import math
import warnings
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from torch import nn

from grasp_env.config import ConfigError, build
from grasp_env.conventions import wrap_angle
from grasp_env.errors import UserError

THETA_ENCODINGS = ("direct", "cos_sin")
RGB_MEAN = 0.5
RGB_STD = 0.25
DEFAULT_DEPTH_SCALE = 0.05
CHECKPOINT_FORMAT = "grasp-features/graspnet"
CHECKPOINT_VERSION = 1
#: What a checkpoint is, for error messages.
CHECKPOINT_EXPECTED = (f"a GraspNet checkpoint (format {CHECKPOINT_FORMAT!r}, version {CHECKPOINT_VERSION}, written "
                       "by learners.model.save_checkpoint, e.g. runs/train/<run>/checkpoint.pt)")


class CheckpointError(UserError):
    """A file that is not a GraspNet checkpoint of this version, or whose weights do not fit the model."""


@dataclass(frozen=True)
class GraspNetConfig:
    """Architecture of a :class:`GraspNet`.

    :param image_size: input ``(H, W)`` in pixels.
    :param grid_size: ``S``, the number of cells along each image side.
    :param channels: output channels of the strided 3x3 conv blocks (each halves the resolution).
    :param fcc_hidden: widths of the hidden layers of the FCC head.
    :param theta_encoding: ``"cos_sin"`` (predict ``cos 2theta, sin 2theta``, symmetric under
        ``theta + pi``; the default, chosen by measurement, see ``scripts/bench_learner.py``) or
        ``"direct"`` (the paper's direct regression of theta).
    :param dropout: dropout probability before each FCC layer.
    :param depth_scale: metres of height that map to 1 in the depth channel.
    """

    image_size: tuple[int, int] = (128, 128)
    grid_size: int = 8
    channels: tuple[int, ...] = (16, 32, 64, 32)
    fcc_hidden: tuple[int, ...] = (256,)
    theta_encoding: str = "cos_sin"
    dropout: float = 0.0
    depth_scale: float = DEFAULT_DEPTH_SCALE
    in_channels: int = field(default=4, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "image_size", tuple(int(s) for s in self.image_size))
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        object.__setattr__(self, "fcc_hidden", tuple(int(c) for c in self.fcc_hidden))
        if len(self.image_size) != 2 or min(self.image_size) < 1:
            raise ValueError(f"image_size must be (H, W) with positive sides, got {self.image_size}")
        if self.grid_size < 1:
            raise ValueError(f"grid_size must be >= 1, got {self.grid_size}")
        if not self.channels or min(self.channels) < 1:
            raise ValueError(f"channels must be a non-empty list of positive ints, got {self.channels}")
        if any(c < 1 for c in self.fcc_hidden):
            raise ValueError(f"fcc_hidden widths must be positive, got {self.fcc_hidden}")
        if self.theta_encoding not in THETA_ENCODINGS:
            raise ValueError(f"theta_encoding must be one of {THETA_ENCODINGS}, got {self.theta_encoding!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must lie in [0, 1), got {self.dropout}")
        if not self.depth_scale > 0.0:
            raise ValueError(f"depth_scale must be > 0 metres, got {self.depth_scale}")
        downsample = 2 ** len(self.channels)
        if any(s < downsample for s in self.image_size):
            raise ValueError(
                f"image_size {self.image_size} is too small for {len(self.channels)} stride-2 blocks "
                f"(needs >= {downsample} pixels per side)"
            )

    @property
    def outputs_per_cell(self) -> int:
        """Channels per cell: x, y, the theta encoding (1 or 2 values), C."""
        return 4 if self.theta_encoding == "direct" else 5

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (lists, no tuples) for YAML and checkpoints."""
        out = asdict(self)
        out.pop("in_channels")
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "GraspNetConfig":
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
    (float, metres) into the network input ``(N, 4, H, W)`` float32 (see the module docstring)."""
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
        raise ValueError(
            f"pixels {pixels[outside][:3].tolist()} lie outside the image [0, {width}] x [0, {height}]"
        )
    gu, gv = u * grid_size / width, v * grid_size / height
    col = np.minimum(np.floor(gu), grid_size - 1).astype(np.int64)
    row = np.minimum(np.floor(gv), grid_size - 1).astype(np.int64)
    rel = np.stack([gu - col, gv - row], axis=1)
    return row, col, rel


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
        height, width = self.config.image_size
        for _ in self.config.channels:
            height, width = (height + 1) // 2, (width + 1) // 2
        return self.config.channels[-1], height, width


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
        layers.append(nn.Linear(previous, config.grid_size**2 * config.outputs_per_cell))
        super().__init__(*layers)


@dataclass(frozen=True)
class GraspProposal:
    """One cell's grasp: pixel ``(u, v)``, ``theta`` in ``(-pi, pi]``, confidence in [0, 1]."""

    u: float
    v: float
    theta: float
    confidence: float
    row: int
    col: int


@dataclass
class GridPrediction:
    """Decoded grid, tensors of shape ``(N, S, S)``: pixel u, v, theta in ``(-pi, pi]``, confidence."""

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
        self.head = FCCHead(self.config, self.backbone.output_shape)

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """The Grasping Features ``(N, C, h, w)`` of normalised images ``(N, 4, H, W)``."""
        self._check_input(images)
        return self.backbone(images)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        self._check_input(images)
        return self.head_forward(self.backbone(images))

    def head_forward(self, features: torch.Tensor) -> torch.Tensor:
        """Cell outputs ``(N, S, S, K)`` from Grasping Features."""
        s, k = self.config.grid_size, self.config.outputs_per_cell
        raw = self.head(features).view(-1, s, s, k)
        xy = torch.sigmoid(raw[..., :2])
        theta = raw[..., 2:-1]
        confidence = torch.sigmoid(raw[..., -1:])
        return torch.cat([xy, theta, confidence], dim=-1)

    def preprocess(self, rgb: np.ndarray | torch.Tensor, depth: np.ndarray | torch.Tensor) -> torch.Tensor:
        """:func:`preprocess_rgbd` with this network's depth scale, on this network's device."""
        return preprocess_rgbd(rgb, depth, self.config.depth_scale).to(self._device())

    @torch.no_grad()
    def predict(self, images: torch.Tensor) -> GridPrediction:
        """Decoded grid for normalised images, computed in eval mode (the mode is restored)."""
        was_training = self.training
        self.eval()
        try:
            grid = self(images.to(self._device()))
        finally:
            self.train(was_training)
        return decode_grid(grid, self.config)

    def propose(self, images: torch.Tensor, top_k: int | None = None) -> list[list[GraspProposal]]:
        """Per image, all cells' grasps (or the ``top_k`` best) sorted by decreasing confidence."""
        return prediction_to_proposals(self.predict(images), top_k)

    def propose_rgbd(
        self, rgb: np.ndarray, depth: np.ndarray, top_k: int | None = None
    ) -> list[list[GraspProposal]]:
        """:meth:`propose` from uint8 RGB and metric depth (one image or a batch)."""
        return self.propose(self.preprocess(rgb, depth), top_k)

    @classmethod
    def from_checkpoint(cls, checkpoint: str | Path | Mapping[str, Any], map_location: str = "cpu") -> "GraspNet":
        """Rebuild the network saved by :func:`save_checkpoint`."""
        state = checkpoint if isinstance(checkpoint, Mapping) else load_checkpoint(checkpoint, map_location)
        model = cls(GraspNetConfig.from_dict(state["model_config"]))
        load_weights(model, state["model_state"])
        return model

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
    if config.theta_encoding == "direct":
        theta = wrap_angle(grid[..., 2])
    else:
        theta = torch.atan2(grid[..., 3], grid[..., 2]) / 2
    return GridPrediction(u=u.expand(n, s, s), v=v.expand(n, s, s), theta=theta, confidence=grid[..., -1])


def prediction_to_proposals(prediction: GridPrediction, top_k: int | None = None) -> list[list[GraspProposal]]:
    """Per image, the cells as :class:`GraspProposal` sorted by decreasing confidence."""
    if top_k is not None and top_k < 1:
        raise ValueError(f"top_k must be >= 1 or None, got {top_k}")
    n, s, _ = prediction.confidence.shape
    fields = [t.detach().cpu().reshape(n, -1).numpy() for t in
              (prediction.u, prediction.v, prediction.theta, prediction.confidence)]
    proposals = []
    for i in range(n):
        order = np.argsort(-fields[3][i], kind="stable")[:top_k]
        proposals.append([
            GraspProposal(u=float(fields[0][i, j]), v=float(fields[1][i, j]), theta=float(fields[2][i, j]),
                          confidence=float(fields[3][i, j]), row=int(j // s), col=int(j % s))
            for j in order
        ])
    return proposals


def proposals_to_actions(proposals: Sequence[GraspProposal], image_size: tuple[int, int]) -> np.ndarray:
    """Normalised env actions ``(k, 3)`` float32 ``[2u/W - 1, 2v/H - 1, theta/pi]`` in the given order."""
    height, width = image_size
    actions = np.array([[2 * p.u / width - 1, 2 * p.v / height - 1, p.theta / math.pi] for p in proposals],
                       dtype=np.float32).reshape(-1, 3)
    if actions.size and (np.abs(actions) > 1.0 + 1e-6).any():
        raise ValueError(f"proposals fall outside the image {width} x {height}: {actions[np.abs(actions).max(1) > 1]}")
    return actions


# --------------------------------------------------------------------------------------------
# Checkpoints: plain dicts of tensors and Python values, loadable with torch.load(weights_only=True)
# --------------------------------------------------------------------------------------------


def check_state_dict(module: nn.Module, state: Mapping[str, torch.Tensor], what: str = "model") -> None:
    """Raise ValueError naming the missing, unexpected and wrongly shaped keys if ``state`` does not
    fit ``module``."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [f"{k}: checkpoint {tuple(state[k].shape)} vs {what} {tuple(own[k].shape)}"
              for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing keys {missing}")
        if unexpected:
            parts.append(f"unexpected keys {unexpected}")
        if shapes:
            parts.append("shape mismatches [" + "; ".join(shapes) + "]")
        raise CheckpointError(f"checkpoint weights do not match the {what} architecture: " + ", ".join(parts))


def load_weights(module: nn.Module, state: Mapping[str, torch.Tensor], what: str = "model") -> None:
    """``module.load_state_dict(state)`` after :func:`check_state_dict`."""
    check_state_dict(module, state, what)
    module.load_state_dict(state)


def save_checkpoint(
    path: str | Path,
    model: GraspNet,
    *,
    ewc_state: Mapping[str, Any] | None = None,
    train_config: Mapping[str, Any] | None = None,
    history: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write weights, model config, training config, task history and EWC state (Fisher, anchor)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "model_config": model.config.to_dict(),
        "model_state": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "train_config": dict(train_config or {}),
        "history": [dict(h) for h in history],
        "ewc": dict(ewc_state) if ewc_state is not None else None,
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`, only ever with ``torch.load(weights_only=True)``.
    A missing file is a FileNotFoundError; anything but a GraspNet checkpoint of this version (another file, a
    pickled module, another format or version, a model config this code does not know) a CheckpointError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}" + (" (a folder)" if path.is_dir() else ""))
    try:
        with warnings.catch_warnings():  # torch's notes on pickle protocols: the error below says it all
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception:  # noqa: BLE001 - whatever torch.load cannot read as tensors and plain values is no checkpoint
        # torch's own message advises weights_only=False, an unsafe load of a file of unknown origin: not passed on
        kind = _non_torch_kind(path)
        raise CheckpointError(f"{path} is not {CHECKPOINT_EXPECTED}: " + (
            f"{kind}, not a torch file" if kind else "it is a pickle that torch's safe loader (weights_only=True) "
            "refuses: it holds more than tensors and plain values (a whole pickled module?) or was not written by "
            "torch.save; this code never unpickles such a file, which could run any code")) from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        held = f"a dict of keys {sorted(map(str, state))[:8]}" if isinstance(state, dict) else f"a {type(state).__name__}"
        raise CheckpointError(f"{path} is not {CHECKPOINT_EXPECTED}: it is a torch file holding {held}")
    if state.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path} is a GraspNet checkpoint of version {state.get('version')!r}; this code reads "
                              f"version {CHECKPOINT_VERSION}")
    missing = [k for k in ("model_config", "model_state", "history") if k not in state]
    if missing:
        raise CheckpointError(f"{path} is a truncated GraspNet checkpoint: it lacks {missing}")
    try:
        GraspNetConfig.from_dict(state["model_config"])
    except ConfigError as err:
        raise CheckpointError(f"{path}: its model config does not fit this version's GraspNetConfig ({err})") from None
    return state


def _non_torch_kind(path: Path) -> str | None:
    """What a file seems to be from its first bytes, in words; None for a torch file (a zip holding a data.pkl)
    or a pickle."""
    with open(path, "rb") as f:
        head = f.read(8)
    if not head:
        return "the file is empty"
    if head.startswith(b"\x89HDF"):
        return "it is an HDF5 file (a grasp store? stores go to --data or --training-data)"
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as archive:
            if any(name.endswith("data.pkl") for name in archive.namelist()):
                return None
        return "it is a zip archive (an SB3 agent's model.zip?)"
    if head[0] == 0x80:  # the PROTO opcode that starts every pickle of protocol 2 or later
        return None
    if all(32 <= b < 127 or b in b"\t\r\n" for b in head):
        return "it is a text file"
    return "it is a file of another kind"


def load_backbone(checkpoint: str | Path | Mapping[str, Any], map_location: str = "cpu") -> Backbone:
    """Only the CNN (the Grasping Features extractor) of a checkpoint, e.g. for an SB3 features
    extractor. ``backbone.config`` holds the architecture; ``backbone.output_shape`` the feature shape."""
    state = checkpoint if isinstance(checkpoint, Mapping) else load_checkpoint(checkpoint, map_location)
    backbone = Backbone(GraspNetConfig.from_dict(state["model_config"]))
    prefix = "backbone."
    weights = {k[len(prefix):]: v for k, v in state["model_state"].items() if k.startswith(prefix)}
    load_weights(backbone, weights, "backbone")
    return backbone
