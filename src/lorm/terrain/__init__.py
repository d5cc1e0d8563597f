"""Terrains the robot walks on (paper "Performance and robustness in different environments").

Each terrain is one entry of :data:`TERRAINS`: a builder that turns a :class:`TerrainConfig` into a
:class:`Terrain` (MJCF snippets plus a height function). Adding a terrain means adding one entry.

==============  ====================================================================  =============
name            meaning                                                               paper
==============  ====================================================================  =============
``plain``       flat ground                                                           Fig. 13
``slope-up``    flat run-in, then a constant uphill of ``angle`` rad                  Fig. 15
``slope-down``  flat run-in, then a constant downhill of ``angle`` rad                Fig. 16
``slopes``      plain, up, plain, down, plain                                         Fig. 19
``uneven``      smooth random heightfield with ``amplitude`` m peak-to-peak, seeded   Fig. 17
==============  ====================================================================  =============

All terrains span x in [-2, 38] m and y in [-5, 5] m: 1440 control steps at 0.6 m/s are 27.6 m.
The robot starts at the origin facing +x on flat ground at height 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lorm.validate import integer, is_finite, is_number

X_MIN, X_MAX = -2.0, 38.0  # terrain extent along the walking direction [m]
HALF_WIDTH = 5.0  # terrain half-width [m]
RUN_IN = 1.0  # flat ground in front of the start before a slope begins [m]
MAX_ANGLE = 0.5  # slopes steeper than this are rejected [rad]


@dataclass(frozen=True)
class TerrainConfig:
    """Which terrain to build and its parameters (ignored where a terrain has no such parameter)."""

    name: str = "plain"
    angle: float = 0.1  # slope angle [rad], paper: 0.1 rad; 0 <= angle < 0.5
    amplitude: float = 0.02  # uneven ground peak-to-peak height [m], >= 0
    seed: int = 0  # uneven ground random seed
    bump_size: float = 0.25  # uneven ground correlation length [m]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in TERRAINS:
            raise ValueError(f"unknown terrain {self.name!r}; valid choices: {', '.join(TERRAINS)}")
        if not is_number(self.angle) or not 0.0 <= self.angle < MAX_ANGLE:
            raise ValueError(f"terrain angle must be in [0, {MAX_ANGLE}) rad, got {self.angle!r}")
        if not is_finite(self.amplitude) or self.amplitude > 0.2:
            raise ValueError(f"terrain amplitude must be in [0, 0.2] m, got {self.amplitude!r}")
        if self.amplitude < 0.0:
            raise ValueError(f"terrain amplitude must be >= 0 m, got {self.amplitude}")
        integer("terrain seed", self.seed, 0)
        if not is_number(self.bump_size) or not 0.0 < self.bump_size <= 10.0:
            raise ValueError(f"terrain bump_size must be in (0, 10] m, got {self.bump_size!r}")


@dataclass
class Terrain:
    """MJCF pieces of one terrain and its ground height z = height(x, y)."""

    name: str
    worldbody_xml: str
    height: Callable[[np.ndarray, np.ndarray], np.ndarray]
    asset_xml: str = ""
    hfield_data: np.ndarray | None = field(default=None, repr=False)  # (nrow, ncol) in [0, 1]

    def profile(self, x: np.ndarray) -> np.ndarray:
        """Ground height along the centre line y = 0 [m]."""
        x = np.asarray(x, dtype=float)
        return self.height(x, np.zeros_like(x))


# Terrain geoms collide with the robot only (contype/conaffinity, see robot/model.py).
_GEOM = 'contype="1" conaffinity="2" condim="3" friction="1 0.005 0.0001"'


def _plain(cfg: TerrainConfig) -> Terrain:
    xml = f'<geom name="floor" type="plane" size="{X_MAX} {HALF_WIDTH} 0.05" material="grid" {_GEOM}/>'
    return Terrain("plain", xml, lambda x, y: np.zeros(np.broadcast(x, y).shape))


def _piecewise_slope(name: str, segments: list[tuple[float, float]]) -> Terrain:
    """Ground made of straight segments, each ``(length along x [m], angle [rad])``.

    Each segment is a thin box whose top face is the segment; consecutive top faces meet exactly.
    The last segment is stretched to reach X_MAX.
    """
    xs, zs = [X_MIN], [0.0]
    angles = []
    for length, angle in segments:
        xs.append(xs[-1] + length)
        zs.append(zs[-1] + length * np.tan(angle))
        angles.append(angle)
    if xs[-1] < X_MAX:
        xs.append(X_MAX)
        zs.append(zs[-1])
        angles.append(0.0)
    thickness = 0.1
    geoms = []
    for i, angle in enumerate(angles):
        x0, x1, z0, z1 = xs[i], xs[i + 1], zs[i], zs[i + 1]
        half_len = 0.5 * np.hypot(x1 - x0, z1 - z0)
        # Box centre: midpoint of the top face moved half a thickness along the face's normal.
        normal = np.array([-np.sin(angle), np.cos(angle)])
        cx, cz = (
            0.5 * (x0 + x1) - 0.5 * thickness * normal[0],
            0.5 * (z0 + z1) - 0.5 * thickness * normal[1],
        )
        material = "grid" if angle == 0.0 else "slope"
        geoms.append(
            f'<geom name="ground{i}" type="box" pos="{cx:.6f} 0 {cz:.6f}" euler="0 {-angle:.6f} 0" '
            f'size="{half_len:.6f} {HALF_WIDTH} {0.5 * thickness}" material="{material}" {_GEOM}/>'
        )
    xs_arr, zs_arr = np.array(xs), np.array(zs)

    def height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(x, dtype=float), xs_arr, zs_arr) + 0.0 * np.asarray(y)

    return Terrain(name, "\n".join(geoms), height)


def _slope_up(cfg: TerrainConfig) -> Terrain:
    return _piecewise_slope("slope-up", [(-X_MIN + RUN_IN, 0.0), (X_MAX, cfg.angle)])


def _slope_down(cfg: TerrainConfig) -> Terrain:
    return _piecewise_slope("slope-down", [(-X_MIN + RUN_IN, 0.0), (X_MAX, -cfg.angle)])


def _slopes(cfg: TerrainConfig) -> Terrain:
    # Paper Fig. 19: plain, uphill, plain, downhill, plain; sized so that a 0.3 m/s walker crosses
    # every part within 1440 control steps (13.8 m).
    a = cfg.angle
    return _piecewise_slope("slopes", [(-X_MIN + RUN_IN, 0.0), (4.0, a), (2.0, 0.0), (4.0, -a)])


def _uneven(cfg: TerrainConfig) -> Terrain:
    """Smooth random ground (paper Fig. 17): low-pass filtered white noise on a 4 cm grid.

    Heights span [0, amplitude] with a flat pad at amplitude / 2 around the start (radius 0.3 m,
    blended over 0.3 m); the whole field is shifted down by amplitude / 2 so the pad is at z = 0.
    The same seed gives the same ground.
    """
    resolution = 0.04  # [m]
    ncol = int(round((X_MAX - X_MIN) / resolution)) + 1
    nrow = int(round(2 * HALF_WIDTH / resolution)) + 1
    rng = np.random.default_rng(cfg.seed)
    noise = rng.standard_normal((nrow, ncol))
    # Gaussian low-pass in the frequency domain with standard deviation bump_size / 2.
    fy = np.fft.fftfreq(nrow, d=resolution)[:, None]
    fx = np.fft.rfftfreq(ncol, d=resolution)[None, :]
    sigma = 0.5 * cfg.bump_size
    smooth = np.fft.irfft2(
        np.fft.rfft2(noise) * np.exp(-2 * (np.pi * sigma) ** 2 * (fx**2 + fy**2)), s=noise.shape
    )
    smooth -= smooth.min()
    smooth /= max(smooth.max(), 1e-12)
    gx = np.linspace(X_MIN, X_MAX, ncol)[None, :]
    gy = np.linspace(-HALF_WIDTH, HALF_WIDTH, nrow)[:, None]
    r = np.hypot(gx, gy)
    blend = np.clip((r - 0.3) / 0.3, 0.0, 1.0)
    data = 0.5 + blend * (smooth - 0.5)  # normalised heights in [0, 1]
    amp = max(cfg.amplitude, 1e-6)  # MuJoCo needs a positive elevation range
    cx, base = 0.5 * (X_MIN + X_MAX), 0.1
    asset = (
        f'<hfield name="uneven" nrow="{nrow}" ncol="{ncol}" '
        f'size="{0.5 * (X_MAX - X_MIN)} {HALF_WIDTH} {amp} {base}"/>'
    )
    geom = (
        f'<geom name="floor" type="hfield" hfield="uneven" pos="{cx} 0 {-0.5 * amp}" '
        f'material="grid" {_GEOM}/>'
    )

    def height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the heightfield, as MuJoCo's triangles do to within 1 mm."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        fxi = np.clip((x - X_MIN) / resolution, 0, ncol - 1.000001)
        fyi = np.clip((y + HALF_WIDTH) / resolution, 0, nrow - 1.000001)
        i0, j0 = fyi.astype(int), fxi.astype(int)
        ty, tx = fyi - i0, fxi - j0
        d = data
        v = (
            d[i0, j0] * (1 - tx) * (1 - ty) + d[i0, j0 + 1] * tx * (1 - ty)
            + d[i0 + 1, j0] * (1 - tx) * ty + d[i0 + 1, j0 + 1] * tx * ty
        )  # fmt: skip
        return amp * (v - 0.5)

    return Terrain("uneven", geom, height, asset_xml=asset, hfield_data=data)


TERRAINS: dict[str, Callable[[TerrainConfig], Terrain]] = {
    "plain": _plain,
    "slope-up": _slope_up,
    "slope-down": _slope_down,
    "slopes": _slopes,
    "uneven": _uneven,
}


def build_terrain(cfg: TerrainConfig) -> Terrain:
    """Build the terrain described by ``cfg`` (validated when the config is made)."""
    return TERRAINS[cfg.name](cfg)
