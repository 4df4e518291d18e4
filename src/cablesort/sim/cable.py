"""Cables as MuJoCo 4 discrete elastic rods (1D ``flexcomp``).

A :class:`CableSpec` is a plain value: geometry, material and its *rest* shape. The rest shape is
given as ``type="direct"`` points, so the curl a real cable keeps is stored as the rod's
reference curvature (MuJoCo keeps the reference curvature of vertices bent in ``qpos0``), not as
elastic energy in a straight rod bent into shape.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablesort.errors import SpecError

CONTACT_PRIORITY = 2
"""Contact priority of cables (and the table): above the gripper pads' 1, so a pad-cable
contact takes the jacket's friction and stiffness, while cable-cable and cable-table contacts,
of equal priority, combine as before (friction: the larger; direct solref: the stiffer)."""

__all__ = [
    "CONTACT_PRIORITY",
    "CableSpec",
    "self_crossings",
    "sample_loop_shape",
    "CableCfg",
    "sample_rest_shape",
    "sample_cable",
    "cable_mjcf",
]


@dataclass(frozen=True)
class CableCfg:
    """Ranges a random cable is drawn from (all SI units).

    Attributes:
        length: Arc length range, m.
        diameter: Outer diameter range, m.
        young: Young's modulus range, Pa, sampled log-uniformly. For a 10 mm cable 2e6..5e7 Pa gives
            a bending stiffness EI of 1e-3..2.5e-2 N m^2: from a soft power cord to a stiff hose.
        density: Mean material density range, kg/m^3 (copper + PVC cables: ~1200..2500).
        friction: Sliding friction coefficient range of the jacket.
        vertex_spacing: Target rest length of one rod element, m. 25 mm: 15-29 vertices per
            cable; 20 mm cost 25 % more per step for no visible change in settled shapes.
        curvature_bias: Std of the constant "memory" curvature, 1/m.
        curvature_wave: Std of the first Fourier mode of the curvature, 1/m (mode k gets 1/k of it).
        loop_prob: Probability that a cable is drawn with a loop that crosses itself (then its
            flex self-collides, about 15 % more per step for that cable). 0 in the classic
            scenes (benchmarks); see :data:`cablesort.sim.scene.SCENE_PRESETS`.
        loop_radius: Radius range of such a loop, m (its curvature peaks at 1 / radius).
        loop_corner: Range of the angle, degrees, by which the loop turns less than a full
            turn between its two passes over the crossing, which is then an open X (the
            strands cross at about 50–87°, 10th to 90th percentile, for the default). The
            constant-curvature loop a little over one turn drawn before 0.10.0 crossed at
            15–50°, where the strands share a stretch of skeleton and no X forms.
        loop_spacing: Rest length of one rod element of a looped cable, m (finer than
            ``vertex_spacing`` so a loop is round, not a hexagon).
    """

    length: tuple[float, float] = (0.35, 0.70)
    diameter: tuple[float, float] = (0.005, 0.015)
    young: tuple[float, float] = (2e6, 5e7)
    density: tuple[float, float] = (1200.0, 2500.0)
    friction: tuple[float, float] = (0.5, 0.9)
    vertex_spacing: float = 0.025
    curvature_bias: float = 4.0
    curvature_wave: float = 10.0
    loop_prob: float = 0.0
    loop_radius: tuple[float, float] = (0.035, 0.06)
    loop_corner: tuple[float, float] = (20.0, 160.0)
    loop_spacing: float = 0.015


@dataclass(frozen=True)
class CableSpec:
    """One cable: a discrete elastic rod.

    Attributes:
        length: Arc length, m.
        diameter: Outer diameter, m (the rod's collision and render radius is half of it).
        young: Young's modulus, Pa (bending stiffness EI = young * pi * r^4 / 4).
        density: Material density, kg/m^3; total mass = density * pi r^2 * length.
        friction: Sliding friction coefficient of the jacket (torsional/rolling from SimCfg).
        rgba: Colour, 4 floats in [0, 1].
        points: (n, 3) rest-shape vertices in world coordinates, m; consecutive distances equal
            ``length / (n - 1)``.
        self_collide: The rod collides with itself (a cable that crosses itself).
    """

    length: float
    diameter: float
    young: float
    density: float
    friction: float
    rgba: tuple[float, float, float, float]
    points: np.ndarray = field(repr=False)
    self_collide: bool = False

    @property
    def radius(self) -> float:
        """Collision/render radius, m."""
        return 0.5 * self.diameter

    @property
    def mass(self) -> float:
        """Total mass, kg."""
        return float(self.density * np.pi * self.radius**2 * self.length)

    @property
    def bending_stiffness(self) -> float:
        """EI in N m^2 for a solid circular section."""
        return float(self.young * np.pi * self.radius**4 / 4.0)

    def validate(self, name: str = "cable") -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        for attr in ("length", "diameter", "young", "density"):
            value = getattr(self, attr)
            if not np.isfinite(value) or value <= 0:
                raise SpecError(f"{name}.{attr}", f"must be a positive number, got {value!r}")
        if not 0 <= self.friction < 10:
            raise SpecError(f"{name}.friction", f"must be in [0, 10), got {self.friction!r}")
        pts = np.asarray(self.points)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 3:
            raise SpecError(f"{name}.points", f"must have shape (n>=3, 3), got {pts.shape}")
        if not np.isfinite(pts).all():
            raise SpecError(f"{name}.points", "contains NaN or Inf")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if seg.min() < 0.25 * self.diameter:
            raise SpecError(f"{name}.points", "consecutive points closer than a quarter diameter")
        if len(self.rgba) != 4 or not all(0 <= c <= 1 for c in self.rgba):
            raise SpecError(f"{name}.rgba", f"must be 4 values in [0, 1], got {self.rgba!r}")


def _self_clearance(xy: np.ndarray, skip: int) -> float:
    """Smallest distance between vertices at least ``skip`` apart along the chain, m."""
    diff = xy[:, None, :] - xy[None, :, :]
    dist = np.linalg.norm(diff, axis=-1)
    idx = np.arange(len(xy))
    far = np.abs(idx[:, None] - idx[None, :]) >= skip
    return float(dist[far].min()) if far.any() else np.inf


def sample_rest_shape(
    length: float, n: int, diameter: float, cfg: CableCfg, rng: np.random.Generator
) -> np.ndarray:
    """Draw a smooth, planar, non-self-intersecting curve of the given arc length.

    The curvature along the arc is a constant "memory" term plus three random Fourier modes; the
    heading is its integral. Curves that come closer to themselves than three diameters are
    redrawn with less curvature.

    Args:
        length: Arc length, m.
        n: Number of vertices (>= 3).
        diameter: Cable diameter, m (sets the self-clearance).
        cfg: Curvature ranges.
        rng: Random generator.

    Returns:
        (n, 2) vertex positions in the plane, centred on their mean, m.
    """
    s = np.linspace(0.0, length, n)
    ds = length / (n - 1)
    scale = 1.0
    for _ in range(50):
        kappa = np.full(n, rng.normal(0.0, cfg.curvature_bias))
        for k in (1, 2, 3):
            kappa += (
                scale
                * rng.normal(0.0, cfg.curvature_wave / k)
                * np.sin(2 * np.pi * k * s / length + rng.uniform(0, 2 * np.pi))
            )
        kappa *= scale
        heading = rng.uniform(0, 2 * np.pi) + np.concatenate([[0.0], np.cumsum(kappa[:-1] * ds)])
        xy = np.zeros((n, 2))
        xy[1:] = np.cumsum(np.c_[np.cos(heading[:-1]), np.sin(heading[:-1])] * ds, axis=0)
        skip = max(3, int(np.ceil(3 * diameter / ds)) + 1)
        if _self_clearance(xy, skip) > 3 * diameter:
            return xy - xy.mean(axis=0)
        scale *= 0.85
    return np.c_[s - s.mean(), np.zeros(n)]  # straight fallback; never self-intersects


def self_crossings(xy: np.ndarray, skip: int = 2) -> list[tuple[int, int]]:
    """Edge pairs ``(i, j)``, ``j >= i + skip``, of a polyline (n, 2) that cross each other."""
    from cablesort.geometry import segment_intersections

    ta, tb = segment_intersections(xy, xy)  # every crossing twice, as (i, j) and (j, i)
    pairs = {(int(a), int(b)) for a, b in zip(ta, tb, strict=True) if int(b) >= int(a) + skip}
    return sorted(pairs)


def sample_loop_shape(
    length: float, n: int, diameter: float, cfg: CableCfg, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A curve that crosses itself once through a loop, with the strand that passes second
    raised over the first at the crossing.

    The curvature is a gentle random background plus one loop: a Gaussian bump of curvature
    (peak 1 / radius, the radius drawn from ``cfg.loop_radius``) that turns the curve by a full
    turn less ``cfg.loop_corner``, centred in the middle half of the arc, so that the strands
    cross as an open X; shapes that cross themselves other than once are redrawn.

    Returns:
        (n, 2) vertex positions centred on their mean, m, and (n,) height offsets of the rod
        axis above the lowest strand, m (the upper strand rests one diameter higher).
    """
    s = np.linspace(0.0, length, n)
    ds = length / (n - 1)
    for _ in range(50):
        radius = rng.uniform(*cfg.loop_radius)
        turn = 2 * np.pi - np.radians(rng.uniform(*cfg.loop_corner))  # rad, between the passes
        sigma = turn * radius / np.sqrt(2 * np.pi)  # m: the bump's peak curvature is 1 / radius
        centre = rng.uniform(0.25, 0.75) * length
        bump = turn / (sigma * np.sqrt(2 * np.pi)) * np.exp(-((s - centre) ** 2) / (2 * sigma**2))
        kappa = rng.normal(0.0, 0.5 * cfg.curvature_bias) + 0.3 * cfg.curvature_wave * np.sin(
            2 * np.pi * s / length + rng.uniform(0, 2 * np.pi)
        )
        kappa = kappa + rng.choice([-1, 1]) * bump
        heading = rng.uniform(0, 2 * np.pi) + np.concatenate([[0.0], np.cumsum(kappa[:-1] * ds)])
        xy = np.zeros((n, 2))
        xy[1:] = np.cumsum(np.c_[np.cos(heading[:-1]), np.sin(heading[:-1])] * ds, axis=0)
        cross = self_crossings(xy)
        if len(cross) == 1:
            (_, j), dz = cross[0], np.zeros(n)
            k = np.arange(n)
            dz += 1.1 * diameter * np.exp(-((k - j - 0.5) ** 2) / (2 * 1.5**2))
            return xy - xy.mean(axis=0), dz
    return np.c_[s - s.mean(), np.zeros(n)], np.zeros(n)  # straight fallback


def sample_cable(
    cfg: CableCfg,
    rng: np.random.Generator,
    centre_xy: np.ndarray,
    z: float,
    extra: np.random.Generator | None = None,
) -> CableSpec:
    """Draw one random cable whose rest shape is centred at ``centre_xy`` at height ``z``.

    Args:
        cfg: Sampling ranges.
        rng: Random generator.
        centre_xy: (2,) centroid of the rest shape in the world, m.
        z: Height of the rod axis, m.
        extra: Generator of the optional scene kinds (a self-crossing loop with probability
            ``cfg.loop_prob``); kept apart from ``rng`` so that scenes without them are drawn
            exactly as before.
    """
    length = float(rng.uniform(*cfg.length))
    diameter = float(rng.uniform(*cfg.diameter))
    young = float(np.exp(rng.uniform(np.log(cfg.young[0]), np.log(cfg.young[1]))))
    density = float(rng.uniform(*cfg.density))
    friction = float(rng.uniform(*cfg.friction))
    hsv_rgb = _random_cable_colour(rng)
    n = max(8, int(round(length / cfg.vertex_spacing)) + 1)
    xy = sample_rest_shape(length, n, diameter, cfg, rng) + np.asarray(centre_xy, float)
    dz, loop = np.zeros(n), False
    if extra is not None and cfg.loop_prob > 0 and extra.uniform() < cfg.loop_prob:
        n_loop = max(8, int(round(length / cfg.loop_spacing)) + 1)
        shape, dz = sample_loop_shape(length, n_loop, diameter, cfg, extra)
        if dz.any():
            xy, loop = shape + np.asarray(centre_xy, float), True
        else:
            dz = np.zeros(n)
    points = np.c_[xy, z + dz]
    return CableSpec(
        length, diameter, young, density, friction, (*hsv_rgb, 1.0), points, self_collide=loop
    )


def _random_cable_colour(rng: np.random.Generator) -> tuple[float, float, float]:
    """Jacket colour: saturated hues, greys, black and white, as real cable bins hold."""
    import colorsys

    kind = rng.uniform()
    if kind < 0.15:  # black / grey / white jackets
        v = float(rng.choice([0.08, 0.35, 0.6, 0.9]) + rng.uniform(-0.05, 0.05))
        return (v, v, v)
    h = rng.uniform()
    s = rng.uniform(0.5, 1.0)
    v = rng.uniform(0.45, 1.0)
    return tuple(float(c) for c in colorsys.hsv_to_rgb(h, s, v))  # type: ignore[return-value]


def cable_mjcf(
    cable: CableSpec,
    name: str,
    rolling: tuple[float, float],
    damping: float,
    contact_solref: tuple[float, float],
    edge_solref: tuple[float, float] = (0.002, 1.0),
    edge_solimp: tuple[float, float, float] | None = None,
) -> str:
    """MJCF ``<flexcomp>`` element of one cable.

    Args:
        cable: The cable.
        name: Flexcomp name (prefix of the generated vertex bodies).
        rolling: (torsional, rolling) friction coefficients, m.
        damping: Rayleigh damping of the rod elasticity, s.
        contact_solref: Contact ``solref`` of the jacket (see :class:`cablesort.sim.SimCfg`).
        edge_solref: ``solref`` of the edge-length equality.
        edge_solimp: Its ``solimp`` (None: MuJoCo's default).

    Returns:
        The XML element as a string.
    """
    pts = " ".join(f"{v:.6f}" for v in np.asarray(cable.points).ravel())
    selfcollide = "auto" if cable.self_collide else "none"
    imp = (
        "" if edge_solimp is None else ' solimp="' + " ".join(f"{v:.8g}" for v in edge_solimp) + '"'
    )

    rgba = " ".join(f"{c:.4f}" for c in cable.rgba)
    friction = f"{cable.friction:.4f} {rolling[0]:.5f} {rolling[1]:.5f}"
    return (
        f'<flexcomp name="{name}" type="direct" dim="1" radius="{cable.radius:.6f}" '
        f'mass="{cable.mass:.6f}" point="{pts}" rgba="{rgba}">'
        f'<edge equality="true" solref="{edge_solref[0]:.6g} {edge_solref[1]:.6g}"{imp}/>'
        f'<elasticity young="{cable.young:.6g}" poisson="0.35" damping="{damping:.6g}"/>'
        f'<contact condim="6" friction="{friction}" selfcollide="{selfcollide}" '
        f'priority="{CONTACT_PRIORITY}" '
        f'solref="{contact_solref[0]:.6g} {contact_solref[1]:.6g}"/>'
        f"</flexcomp>"
    )
