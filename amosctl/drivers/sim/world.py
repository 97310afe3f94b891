"""Worlds as data: a TOML file lists terrain patches, objects and light sources.

A patch is a rectangle of one terrain class (``hard``, ``loose``, ``rough``, ``vegetated``) with its
top at ``top_z``; classes with relief become heightfields. The class sets friction, softness, relief
and the camera texture (overridable per patch); it is also the ground-truth label for terrain
classification (:meth:`World.terrain_at`). Objects are boxes (obstacles, steps, platforms, walls).
Below everything lies a large safety floor so a robot that walks off a patch never falls for ever.

Example::

    name = "rough"
    [[patches]]
    terrain = "rough"
    x = [-0.6, 3.0]
    y = [-1.0, 1.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import mujoco
import numpy as np
from pydantic import BaseModel, Field, model_validator

from amosctl import paths
from amosctl.drivers.sim.ground import BekkerGround, GroundModel, RftGround, layer_depth, patch_seed
from amosctl.drivers.sim.textures import TEXTURE_SIZE, terrain_texture
from amosctl.limits import MAX_HEIGHTFIELD_CELLS, MAX_WORLD_EXTENT_M
from amosctl.robot import TerrainClass
from amosctl.tomlconfig import STRICT_FINITE, load_model

Coord = Annotated[float, Field(ge=-MAX_WORLD_EXTENT_M, le=MAX_WORLD_EXTENT_M)]
"""A world coordinate or extent (m): finite and within +-MAX_WORLD_EXTENT_M (docs/limits.md#worlds)."""

WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2
"""World geoms collide with the robot (see body.ROBOT_CONTYPE), not with each other."""


class Material(BaseModel):
    """Contact and shape of one terrain class."""

    model_config = STRICT_FINITE

    friction: float = Field(gt=0, le=5, description="sliding friction coefficient (-)")
    softness_s: float = Field(
        0.02, ge=0.002, le=1, description="contact time constant: larger = softer ground (s)"
    )
    relief_m: float = Field(0.0, ge=0, le=0.2, description="peak-to-peak height of bumps, 0 = flat (m)")
    grain_m: float = Field(0.02, gt=0, le=1, description="horizontal size of bumps (m)")


class Materials(BaseModel):
    """Default material per terrain class (chosen; friction and softness after the measurements in
    docs/simulator.md#terrain-and-friction)."""

    model_config = STRICT_FINITE

    hard: Material = Field(default_factory=lambda: Material(friction=0.8))
    loose: Material = Field(
        default_factory=lambda: Material(friction=0.6, softness_s=0.04, relief_m=0.006, grain_m=0.015)
    )
    rough: Material = Field(
        default_factory=lambda: Material(friction=0.9, softness_s=0.02, relief_m=0.02, grain_m=0.03)
    )
    vegetated: Material = Field(
        default_factory=lambda: Material(friction=0.5, softness_s=0.05, relief_m=0.01, grain_m=0.05)
    )


class Patch(BaseModel):
    """A rectangle of ground of one terrain class."""

    model_config = STRICT_FINITE

    terrain: TerrainClass = "hard"
    x: tuple[Coord, Coord] = Field(description="[x_min, x_max] (m)")
    y: tuple[Coord, Coord] = Field((-1.0, 1.0), description="[y_min, y_max] (m)")
    top_z: float = Field(0.0, ge=-5, le=5, description="height of the (mean) surface (m)")
    friction: float | None = Field(None, gt=0, le=5, description="override of the class friction (-)")
    relief_m: float | None = Field(None, ge=0, le=0.2, description="override of the class relief (m)")
    seed: int = Field(0, ge=0, description="heightfield seed (combined with the driver seed)")
    ground: GroundModel | None = Field(
        None, description="a yielding ground (rft | bekker | grass, docs/terramechanics.md); none = rigid"
    )

    @model_validator(mode="after")
    def _ordered(self) -> Patch:
        for axis in ("x", "y"):
            lo, hi = getattr(self, axis)
            if not hi > lo:
                raise ValueError(f"{axis} must be [min, max] with max > min, got [{lo}, {hi}]")
        g = self.ground
        if isinstance(g, BekkerGround) and g.stone_max_m < g.stone_min_m:
            raise ValueError(f"ground.stone_max_m ({g.stone_max_m}) must be >= stone_min_m ({g.stone_min_m})")
        if isinstance(g, RftGround) and g.depth_spread_m >= g.depth_m:
            raise ValueError(f"ground.depth_spread_m ({g.depth_spread_m}) must be < depth_m ({g.depth_m})")
        return self


class Box(BaseModel):
    """A solid box: obstacle, step, platform or wall."""

    model_config = STRICT_FINITE

    name: str = ""
    center: tuple[Coord, Coord, Coord] = Field(description="centre (m)")
    size: tuple[Coord, Coord, Coord] = Field(description="full extents x, y, z (m)")
    yaw_deg: float = Field(0.0, ge=-360, le=360, description="rotation about z (deg)")
    terrain: TerrainClass = Field("hard", description="material and texture class")
    color: tuple[float, float, float] | None = Field(None, description="RGB in [0, 1]; None = texture")

    @model_validator(mode="after")
    def _positive(self) -> Box:
        if min(self.size) <= 0:
            raise ValueError(f"size must be positive, got {list(self.size)}")
        return self


class LightSource(BaseModel):
    """A point light the light sensors respond to (and the camera sees)."""

    model_config = STRICT_FINITE

    position: tuple[Coord, Coord, Coord] = Field(description="position (m)")
    intensity: float = Field(1.0, gt=0, le=1e6, description="relative intensity (irradiance at 1 m)")


class Start(BaseModel):
    """Where the robot starts; its height is found from the terrain under its feet."""

    model_config = STRICT_FINITE

    x: float = Field(0.0, ge=-100, le=100, description="trunk centre x (m)")
    y: float = Field(0.0, ge=-100, le=100, description="trunk centre y (m)")
    yaw_deg: float = Field(0.0, ge=-360, le=360, description="heading, 0 = +x (deg)")


class World(BaseModel):
    """A named world: patches of ground, objects and light sources."""

    model_config = STRICT_FINITE

    name: str = ""
    description: str = ""
    start: Start = Field(default_factory=Start)
    patches: list[Patch] = Field(min_length=1)
    objects: list[Box] = Field(default_factory=list)
    lights: list[LightSource] = Field(default_factory=list)
    materials: Materials = Field(default_factory=Materials)

    @model_validator(mode="after")
    def _bounded_heightfields(self) -> World:
        per_patch = heightfield_cells(self, per_patch=True)
        cells = sum(per_patch)
        if cells > MAX_HEIGHTFIELD_CELLS:
            worst = max(range(len(per_patch)), key=per_patch.__getitem__)
            raise ValueError(
                f"the patches need {cells} heightfield cells (most: patches.{worst}, {per_patch[worst]}), "
                f"more than {MAX_HEIGHTFIELD_CELLS}: make them smaller (docs/limits.md#worlds)"
            )
        return self

    def material(self, patch: Patch | Box) -> Material:
        """The effective material of a patch or object (class default plus overrides)."""
        base = getattr(self.materials, patch.terrain)
        update: dict[str, float] = {}
        if isinstance(patch, Patch):
            if patch.friction is not None:
                update["friction"] = patch.friction
            if patch.relief_m is not None:
                update["relief_m"] = patch.relief_m
        else:
            update["relief_m"] = 0.0
        return base.model_copy(update=update)

    def terrain_at(self, x: float, y: float) -> str | None:
        """The terrain class of the topmost patch or object top under (x, y); None off the world."""
        best: tuple[float, str] | None = None
        for p in self.patches:
            if p.x[0] <= x <= p.x[1] and p.y[0] <= y <= p.y[1] and (best is None or p.top_z > best[0]):
                best = (p.top_z, p.terrain)
        for o in self.objects:
            c, s = math.cos(math.radians(-o.yaw_deg)), math.sin(math.radians(-o.yaw_deg))
            dx, dy = x - o.center[0], y - o.center[1]
            lx, ly = c * dx - s * dy, s * dx + c * dy
            top = o.center[2] + o.size[2] / 2
            if abs(lx) <= o.size[0] / 2 and abs(ly) <= o.size[1] / 2 and (best is None or top > best[0]):
                best = (top, o.terrain)
        return best[1] if best else None

    def lowest_z(self) -> float:
        """The lowest terrain surface (for the safety floor and off-world detection)."""
        tops = [p.top_z - self.material(p).relief_m for p in self.patches]
        tops += [
            p.top_z - getattr(p.ground, "depth_m", 0.0) - getattr(p.ground, "depth_spread_m", 0.0)
            for p in self.patches
        ]
        tops += [o.center[2] - o.size[2] / 2 for o in self.objects]
        return min(tops)


def heightfield_cells(world: World, per_patch: bool = False) -> Any:
    """How many grid cells building ``world`` allocates: each rough patch's heightfield (at its grain,
    :func:`build_world`), each stony patch's, and the yielding ground's lookup over all its patches
    (:func:`~amosctl.drivers.sim.ground.build_field`, counted for each yielding patch as its own area).
    A 300 m x 300 m rough patch once needed 20 GB. ``per_patch``: the list of counts, one per patch."""
    from amosctl.drivers.sim.ground import FIELD_CELL_M

    def grid(lx: float, ly: float, res: float) -> int:
        return (round(lx / res) + 1) * (round(ly / res) + 1)

    def lookup(lx: float, ly: float) -> int:  # the ground lookup, with its 0.5 m margin on each side
        return math.ceil((lx + 1.0) / FIELD_CELL_M) * math.ceil((ly + 1.0) / FIELD_CELL_M)

    counts = []
    for patch in world.patches:
        lx, ly = patch.x[1] - patch.x[0], patch.y[1] - patch.y[0]
        g = patch.ground
        n = 0
        if g is not None:
            n += lookup(lx, ly)
            if g.model != "grass" and getattr(g, "stone_cover", 0.0) > 0:
                n += grid(lx, ly, HFIELD_MIN_RES_M)
        if g is None or g.model == "grass":
            mat = world.material(patch)
            if mat.relief_m > 0:
                n += grid(lx, ly, max(HFIELD_MIN_RES_M, mat.grain_m / 2))
        counts.append(n)
    yielding = [p for p in world.patches if p.ground is not None]
    if len(yielding) > 1:  # the lookup covers their bounding box, gaps included: charge the gaps too
        lx = max(p.x[1] for p in yielding) - min(p.x[0] for p in yielding)
        ly = max(p.y[1] for p in yielding) - min(p.y[0] for p in yielding)
        own = sum(lookup(p.x[1] - p.x[0], p.y[1] - p.y[0]) for p in yielding)
        box = lookup(lx, ly)
        first = world.patches.index(yielding[0])
        counts[first] += max(0, box - own)
    return counts if per_patch else sum(counts)


def list_worlds() -> list[str]:
    """Names of the shipped worlds."""
    return paths.list_named("worlds")


def load_world(world: str | Path | World) -> World:
    """A World from a shipped name, a path, or as given. Raises ConfigError naming file and field."""
    if isinstance(world, World):
        return world
    path = paths.resolve("worlds", world)
    loaded = load_model(World, path)
    if not loaded.name:
        loaded.name = path.stem
    return loaded


def _heights(patch: Patch, mat: Material, seed: int, res_m: float) -> tuple[np.ndarray, int, int]:
    """Smoothed random heights in [0, 1] on a grid of about ``res_m``; rows along y, columns along x."""
    ncol = max(3, int(round((patch.x[1] - patch.x[0]) / res_m)) + 1)
    nrow = max(3, int(round((patch.y[1] - patch.y[0]) / res_m)) + 1)
    rng = np.random.default_rng([patch.seed, seed])
    raw = rng.random((nrow, ncol))
    # box blur over about one grain, by cumulative sums (fast, deterministic)
    k = max(1, int(round(mat.grain_m / res_m)))
    for axis in (0, 1):
        pad = np.concatenate([np.take(raw, [0] * k, axis=axis), raw, np.take(raw, [-1] * k, axis=axis)], axis)
        c = np.cumsum(pad, axis=axis)
        n = raw.shape[axis]
        raw = (
            np.take(c, np.arange(2 * k, 2 * k + n), axis=axis) - np.take(c, np.arange(0, n), axis=axis)
        ) / (2 * k)
    raw -= raw.min()
    peak = raw.max()
    return (raw / peak if peak > 0 else raw), nrow, ncol


def _material_asset(spec: mujoco.MjSpec, terrain: str, seed: int, repeat: tuple[float, float]) -> str:
    name = f"mat_{terrain}_{seed}_{repeat[0]:.3f}_{repeat[1]:.3f}"
    if spec.material(name) is not None:
        return name
    tex_name = f"tex_{terrain}_{seed}"
    if spec.texture(tex_name) is None:
        tex = spec.add_texture(
            name=tex_name,
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=TEXTURE_SIZE,
            height=TEXTURE_SIZE,
            nchannel=3,
        )
        tex.data = terrain_texture(terrain, seed)
    mat = spec.add_material(name=name, texrepeat=list(repeat), texuniform=False)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex_name
    return name


_TEXTURE_TILE_M = 0.5
"""Ground length one texture image covers (m): a 160 px camera view then sees ~0.3-0.5 tiles."""
HFIELD_MIN_RES_M = 0.0125
"""Finest heightfield grid (m); the grid is half a grain, but never finer than this (each foot sphere on a
finer grid touches many more cells: 24 instead of 13 contacts, 25 % slower, same gait)."""


def _world_geom(spec: mujoco.MjSpec, mat: Material, **kw: object) -> mujoco.MjsGeom:
    geom = spec.worldbody.add_geom(**kw)
    geom.contype, geom.conaffinity, geom.group = WORLD_CONTYPE, WORLD_CONAFFINITY, 0
    geom.priority = 1  # the terrain's friction wins over the foot's (MuJoCo takes the max otherwise)
    geom.friction = [mat.friction, 0.005, 0.0001]
    geom.solref = [mat.softness_s, 1.0]
    return geom


STONE_RES_M = 0.02
"""Grid of the stones' heightfield (m): the robot's trunk box lies over ~100 cells of it, and each is a
collision test every substep: at 1.25 cm a physics step cost 3.5 times that of a flat world, at 2 cm
2.3 times. Stones of 2-4 cm are then 1-2 cells across (rounded bumps)."""


def _stones(patch: Patch, g: BekkerGround, seed: int, res_m: float) -> tuple[np.ndarray, int, int]:
    """Heights in [0, 1] of a rigid base with domed stones: 0 = the base (``depth_m`` below top_z), 1 =
    ``stone_protrusion_m`` above top_z; stone sizes, places and heights drawn from the patch's generator."""
    ncol = max(3, int(round((patch.x[1] - patch.x[0]) / res_m)) + 1)
    nrow = max(3, int(round((patch.y[1] - patch.y[0]) / res_m)) + 1)
    span = g.depth_m + g.stone_protrusion_m
    z = np.zeros((nrow, ncol))
    rng = patch_seed(patch, seed)
    rng.random()  # same stream as the field: the first draw belongs to the layer thickness
    rng = np.random.default_rng(rng.integers(2**63))
    mean_d = (g.stone_min_m + g.stone_max_m) / 2
    area = (patch.x[1] - patch.x[0]) * (patch.y[1] - patch.y[0])
    count = int(round(g.stone_cover * area / (math.pi * mean_d**2 / 4)))
    xs = np.arange(ncol) * res_m
    ys = np.arange(nrow) * res_m
    for cx, cy, dia, top in zip(
        rng.uniform(0, xs[-1], count),
        rng.uniform(0, ys[-1], count),
        rng.uniform(g.stone_min_m, g.stone_max_m, count),
        rng.uniform(-0.5, 1.0, count),
        strict=True,
    ):
        rad = dia / 2
        top_above_base = g.depth_m + top * g.stone_protrusion_m if top > 0 else g.depth_m + top * rad
        i0, i1 = np.searchsorted(ys, [cy - rad, cy + rad])
        j0, j1 = np.searchsorted(xs, [cx - rad, cx + rad])
        dy = ys[i0:i1, None] - cy
        dx = xs[None, j0:j1] - cx
        cap = top_above_base - rad + np.sqrt(np.maximum(rad * rad - dx * dx - dy * dy, 0.0))
        cap = np.where(dx * dx + dy * dy <= rad * rad, cap, 0.0)
        z[i0:i1, j0:j1] = np.maximum(z[i0:i1, j0:j1], cap)
    return np.clip(z / span, 0.0, 1.0), nrow, ncol


STONE_TILE_CELLS = 25
"""Cells per side of one tile of a stony patch's heightfield. MuJoCo's ray test against a heightfield
scans every cell in the rectangle the ray's path spans once the ray starts inside the field's bounding
box, as the tibia IR rays do (docs/simulator.md#speed-with-yielding-ground): up to ~170 us a ray on one
5 m x 2.5 m field, a few us on a 0.5 m tile. 25 cells of ``STONE_RES_M`` are 0.5 m, one texture tile
(``_TEXTURE_TILE_M``), so the tiles' textures join without a seam."""


@dataclass(frozen=True)
class HfieldTile:
    """One tile of a split heightfield: its samples as MuJoCo will store them and its placement relative
    to the single field's geom (centre ``x``, ``y`` in world coordinates, ``z`` above the single geom)."""

    data: np.ndarray
    x: float
    y: float
    z: float
    half_x: float
    half_y: float
    size_z: float
    base: float


def stone_tiles(patch: Patch, heights: np.ndarray, size_z: float, base: float) -> list[HfieldTile]:
    """Split the heights of one field over ``patch`` (rows along y, columns along x) into tiles of
    ``STONE_TILE_CELLS`` cells that share their border samples, so the tiled surface is the single
    field's surface: the same samples at the same places, the same two triangles per cell.

    MuJoCo rescales every heightfield's samples to [0, 1] when it compiles (in float32; mjsHField
    userdata, https://mujoco.readthedocs.io/en/stable/XMLreference.html#asset-hfield), so a tile with a
    smaller range than the whole field gets a smaller ``size_z`` and a raised geom, both computed from the
    float32 samples MuJoCo normalises, and a base lowered by the same amount (the bottom stays put)."""
    nrow, ncol = heights.shape
    x32 = heights.astype(np.float32)
    lo, hi = float(x32.min()), float(x32.max())
    span = hi - lo if hi > lo else 1.0
    dx = (patch.x[1] - patch.x[0]) / (ncol - 1)
    dy = (patch.y[1] - patch.y[0]) / (nrow - 1)
    tiles = []
    for r0 in range(0, nrow - 1, STONE_TILE_CELLS):
        r1 = min(r0 + STONE_TILE_CELLS, nrow - 1)
        for c0 in range(0, ncol - 1, STONE_TILE_CELLS):
            c1 = min(c0 + STONE_TILE_CELLS, ncol - 1)
            sub = x32[r0 : r1 + 1, c0 : c1 + 1]
            t_lo, t_hi = float(sub.min()), float(sub.max())
            raise_z = size_z * (t_lo - lo) / span
            tiles.append(
                HfieldTile(
                    data=sub,
                    x=patch.x[0] + (c0 + c1) / 2 * dx,
                    y=patch.y[0] + (r0 + r1) / 2 * dy,
                    z=raise_z,
                    half_x=(c1 - c0) * dx / 2,
                    half_y=(r1 - r0) * dy / 2,
                    size_z=size_z * (t_hi - t_lo) / span if t_hi > t_lo else size_z,
                    base=base + raise_z,
                )
            )
    return tiles


def _yielding_patch(
    spec: mujoco.MjSpec, world: World, i: int, patch: Patch, seed: int, material: str
) -> None:
    """A yielding patch: its surface is visual only (the ground forces carry the robot there), over a
    rigid base at the layer's depth; a Bekker patch's base carries its stones."""
    g = patch.ground
    assert g is not None
    mat = world.material(patch)
    lx, ly = patch.x[1] - patch.x[0], patch.y[1] - patch.y[0]
    cx, cy = (patch.x[0] + patch.x[1]) / 2, (patch.y[0] + patch.y[1]) / 2
    base = 0.05
    surface = _world_geom(
        spec,
        mat,
        name=f"patch_{i}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[cx, cy, patch.top_z - base / 2],
        size=[lx / 2, ly / 2, base / 2],
        material=material,
    )
    surface.contype = surface.conaffinity = 0
    rigid = mat.model_copy(update={"friction": g.base_friction})
    depth = layer_depth(patch, seed)
    if isinstance(g, BekkerGround) and g.stone_cover > 0:
        heights, _, _ = _stones(patch, g, seed, STONE_RES_M)
        for j, tile in enumerate(stone_tiles(patch, heights, g.depth_m + g.stone_protrusion_m, base)):
            hf = spec.add_hfield(
                name=f"hf_{i}_{j}",
                size=[tile.half_x, tile.half_y, tile.size_z, tile.base],
                nrow=tile.data.shape[0],
                ncol=tile.data.shape[1],
                userdata=tile.data.ravel().tolist(),
            )
            repeat = (2 * tile.half_x / _TEXTURE_TILE_M, 2 * tile.half_y / _TEXTURE_TILE_M)
            _world_geom(
                spec,
                rigid,
                name=f"patch_{i}_base" if j == 0 else f"patch_{i}_base_{j}",
                type=mujoco.mjtGeom.mjGEOM_HFIELD,
                hfieldname=hf.name,
                pos=[tile.x, tile.y, patch.top_z - depth + tile.z],
                material=_material_asset(spec, patch.terrain, patch.seed, repeat),
            )
    else:
        _world_geom(
            spec,
            rigid,
            name=f"patch_{i}_base",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[cx, cy, patch.top_z - depth - base / 2],
            size=[lx / 2, ly / 2, base / 2],
            material=material,
        )


def build_world(spec: mujoco.MjSpec, world: World, seed: int, floor_depth_m: float) -> None:
    """Add the world's patches, objects, lights and the safety floor to ``spec``."""
    for i, patch in enumerate(world.patches):
        mat = world.material(patch)
        lx, ly = patch.x[1] - patch.x[0], patch.y[1] - patch.y[0]
        cx, cy = (patch.x[0] + patch.x[1]) / 2, (patch.y[0] + patch.y[1]) / 2
        repeat = (lx / _TEXTURE_TILE_M, ly / _TEXTURE_TILE_M)
        material = _material_asset(spec, patch.terrain, patch.seed, repeat)
        base = 0.05
        if patch.ground is not None and patch.ground.model != "grass":
            _yielding_patch(spec, world, i, patch, seed, material)
        elif mat.relief_m > 0:
            heights, nrow, ncol = _heights(patch, mat, seed, max(HFIELD_MIN_RES_M, mat.grain_m / 2))
            hf = spec.add_hfield(
                name=f"hf_{i}",
                size=[lx / 2, ly / 2, mat.relief_m, base],
                nrow=nrow,
                ncol=ncol,
                userdata=heights.ravel().tolist(),
            )
            mean = float(heights.mean()) * mat.relief_m
            _world_geom(
                spec,
                mat,
                name=f"patch_{i}",
                type=mujoco.mjtGeom.mjGEOM_HFIELD,
                hfieldname=hf.name,
                pos=[cx, cy, patch.top_z - mean],
                material=material,
            )
        else:
            _world_geom(
                spec,
                mat,
                name=f"patch_{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[cx, cy, patch.top_z - base / 2],
                size=[lx / 2, ly / 2, base / 2],
                material=material,
            )
    for i, obj in enumerate(world.objects):
        mat = world.material(obj)
        half = math.radians(obj.yaw_deg) / 2
        kw: dict[str, object] = {
            "name": obj.name or f"object_{i}",
            "type": mujoco.mjtGeom.mjGEOM_BOX,
            "pos": list(obj.center),
            "size": [s / 2 for s in obj.size],
            "quat": [math.cos(half), 0, 0, math.sin(half)],
        }
        if obj.color is not None:
            kw["rgba"] = [*obj.color, 1.0]
        else:
            repeat = (max(obj.size[0], obj.size[1]) / _TEXTURE_TILE_M, obj.size[2] / _TEXTURE_TILE_M)
            kw["material"] = _material_asset(spec, obj.terrain, 0, repeat)
        _world_geom(spec, mat, **kw)
    for i, light in enumerate(world.lights):
        spec.worldbody.add_light(
            name=f"source_{i}",
            pos=list(light.position),
            diffuse=[0.6, 0.6, 0.5],
            castshadow=False,
            type=mujoco.mjtLightType.mjLIGHT_SPOT,
            dir=[0, 0, -1],
            cutoff=80,
        )
        lamp = spec.worldbody.add_geom(
            name=f"lamp_{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.02, 0, 0],
            pos=list(light.position),
            rgba=[1.0, 0.95, 0.6, 1.0],
        )
        lamp.contype = lamp.conaffinity = 0
        lamp.group = 3
    floor_mat = world.materials.hard
    _world_geom(
        spec,
        floor_mat,
        name="safety_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[0, 0, world.lowest_z() - floor_depth_m],
        size=[50, 50, 1],
        rgba=[0.3, 0.3, 0.32, 1],
    )
    spec.worldbody.add_light(
        name="sun",
        pos=[0, 0, 4],
        dir=[0.2, 0.1, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.7, 0.7, 0.7],
        castshadow=False,
    )
