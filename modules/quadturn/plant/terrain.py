"""Terrain descriptions and their DART geometry.

A :class:`TerrainSpec` is a pure description (flat, the paper's Fig. 17 irregular terrain, or seeded random boxes);
:func:`build_terrain` turns it into an immobile DART skeleton whose collision shapes are boxes only (supported by
every DART collision detector). The ground is one large box whose top face is the plane z = 0; irregularities are
boxes standing on it, each described by ``(center_xyz, size_xyz, yaw)``.

The paper's terrain (Fig. 17, §V): four irregularities 0.017, 0.02, 0.015 and 0.017 m high, listed clockwise
(seen from above) around the r = 1.5 m circle the robot trots. The robot starts at the origin heading +x and turns
left for ``direction=+1`` (circle centre (0, r)) or right for ``direction=-1`` (centre (0, -r)). Placement chosen
here: the first bump is 45° of travel after the start, the others follow clockwise at 90° steps, so the four sit at
travel angles 45°, 135°, 225°, 315° and the start is on flat ground. Each bump is a low box straddling the path,
yawed tangent to the circle: ``bump_length`` (default 0.4 m) along the path, ``bump_width`` (default 0.7 m)
across it, which covers the 0.35 m foot track with room for the path error the controller corrects. The paper
does not give the bumps' profile: by default each is one box with vertical faces as high as the bump;
``bump_steps`` = n > 1 builds each as n stacked boxes (a stepped mound, tops at h k/n, each layer ``bump_run`` wider
on every side than the one above), whose n-times-lower steps a 2 cm foot sphere rolls over more easily.
``bump_scale`` multiplies the four heights (a paper-like terrain for a robot of another size).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

PAPER_BUMP_HEIGHTS = (0.017, 0.02, 0.015, 0.017)
"""Fig. 17 irregularity heights (m), in clockwise order around the circle."""
FRICTION = 0.6
"""Coulomb coefficient given to terrain shapes: the paper's dynamic coefficient (see :mod:`quadturn.plant.contact`)."""
FRICTION_STATIC = 0.9
"""The paper's static coefficient, the default of ``friction_static``."""

Box = tuple[tuple[float, float, float], tuple[float, float, float], float]
"""``(center_xyz, size_xyz, yaw)`` of a box in the world (m, m, rad)."""
MAX_LENGTH = 1000.0
"""Largest length (m) any terrain field may have."""
MAX_BUMP_SCALE = 100.0
"""Largest ``bump_scale`` (2 m bumps)."""
MAX_FRICTION = 10.0
"""Largest Coulomb coefficient accepted."""
OPTIONAL = ("friction_static",)
"""Fields that take None (null) for off."""
KINDS = ("flat", "paper", "random")
"""Terrain kinds (``kind``): a flat ground, the paper's bumps on the circle, random boxes."""
CONTACT_SOLVERS = ("nsgs", "dantzig")
"""DART boxed-LCP solvers ``contact_solver`` names: NSGS (the default) or Dantzig (the solver of every table before
issue 26; see :class:`TerrainSpec`)."""


class TerrainError(ValueError):
    """A bad terrain description: ``field`` (empty: the whole mapping), ``message``, and ``causes``: the fields
    whose sizes a too small ``ground_size`` fails to cover. ``str()`` is ``terrain.<field>: <message>``."""

    def __init__(self, field: str, message: str, causes: tuple[str, ...] = ()):
        self.field, self.message, self.causes = field, message, causes
        super().__init__(f"terrain.{field}: {message}" if field else f"terrain: {message}")


@dataclass(frozen=True)
class TerrainSpec:
    """Description of the ground the plant stands on. Build with :meth:`flat`, :meth:`paper`, :meth:`random` or
    :meth:`from_dict`. All lengths in m.

    Fields used per kind: ``paper``: radius, direction, bump_length, bump_width, bump_steps, bump_run,
    first_angle, bump_scale; ``random``: seed, max_height, density (boxes per m² of the square), extent (half side
    of the square centred at the origin), min_size/max_size (box footprint side range), clear_radius (disc around the
    origin kept flat for the start).
    ``ground_size`` is the side of the square ground box, ``friction`` the terrain's Coulomb coefficient.
    ``friction_static`` (default 0.9 with ``friction`` 0.6: the paper's pair; None: one coefficient) makes
    ``friction`` the dynamic coefficient of a static/dynamic pair: each foot contact uses ``friction_static`` while
    the foot sticks (:class:`~quadturn.plant.Plant`, :data:`~quadturn.plant.contact.STICK_SPEED`).
    ``contact_solver`` (default ``"nsgs"``) is the DART boxed-LCP solver of the contacts: NSGS bounds each foot's
    friction by its final normal force on a Coulomb cone, so the robot slides at ``friction``, cold-started every
    step so that a step depends on the state alone; ``"dantzig"`` (the solver of the tables before issue 26) bounds
    it by the frictionless normal force (the robot on its PD legs slides at 0.70 of ``friction``)
    (docs/background/fidelity.md, Friction).
    """

    __pydantic_config__ = {"use_attribute_docstrings": True}
    """For ``quadturn schema``: the field docstrings below become the JSON Schema's descriptions."""

    kind: str = "flat"
    """The ground: ``flat``, ``paper`` (the paper's four bumps on the circle, Fig. 17) or ``random`` (seeded boxes)."""
    radius: float = 1.5
    """``paper``: radius of the circle the bumps sit on (m); in a scenario, the controller's ``radius`` unless given."""
    direction: int = 1
    """``paper``: +1 circle centre on the left (0, r), -1 on the right; in a scenario, the controller's
    ``turn_dir`` unless given."""
    bump_length: float = 0.4
    """``paper``: each bump's length along the path (m)."""
    bump_width: float = 0.7
    """``paper``: each bump's width across the path (m)."""
    bump_steps: int = 1
    """``paper``: boxes stacked per bump (1: one box with vertical faces; n: a stepped mound of n layers)."""
    bump_run: float = 0.03
    """``paper``, ``bump_steps`` > 1: how much wider each layer is on every side than the one above (m)."""
    first_angle: float = math.pi / 4
    """``paper``: travel angle of the first bump from the start (rad); the others follow at 90° steps."""
    bump_scale: float = 1.0
    """``paper``: factor on the Fig. 17 heights :data:`PAPER_BUMP_HEIGHTS` (1: the paper's; a scenario's
    ``relative.terrain.bump_height`` sets it from the robot's stance height)."""
    seed: int = 0
    """``random``: seed of the boxes; in a scenario, the scenario's ``seed`` unless given."""
    max_height: float = 0.02
    """``random``: tallest box (m); heights are uniform in (0, max_height]."""
    density: float = 1.0
    """``random``: boxes per m² of the square."""
    extent: float = 3.0
    """``random``: half side of the square of boxes, centred at the origin (m)."""
    min_size: float = 0.1
    """``random``: smallest box footprint side (m)."""
    max_size: float = 0.5
    """``random``: largest box footprint side (m)."""
    clear_radius: float = 0.6
    """``random``: disc around the origin kept flat for the start (m)."""
    ground_size: float = 40.0
    """Side of the square ground box whose top face is z = 0 (m)."""
    friction: float = FRICTION
    """Coulomb friction coefficient of the terrain (the dynamic one when ``friction_static`` is given)."""
    friction_static: float | None = FRICTION_STATIC
    """Static coefficient of a static/dynamic pair, at least ``friction`` (null: one coefficient, ``friction``)."""
    contact_solver: str = CONTACT_SOLVERS[0]
    """DART's boxed-LCP solver of the contacts: ``nsgs`` (the default) or ``dantzig`` (docs/background/fidelity.md,
    Friction and the contact solver)."""
    _boxes: tuple[Box, ...] = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check(self)
        object.__setattr__(self, "_boxes", tuple(_make_boxes(self)))

    @classmethod
    def flat(cls, **kw: Any) -> TerrainSpec:
        """Flat ground: the plane z = 0."""
        return cls(kind="flat", **kw)

    @classmethod
    def paper(cls, radius: float = 1.5, direction: int = 1, **kw: Any) -> TerrainSpec:
        """The paper's Fig. 17 terrain around the circle of ``radius`` turned in ``direction`` (+1 left, -1 right)."""
        return cls(kind="paper", radius=radius, direction=direction, **kw)

    @classmethod
    def random(cls, seed: int = 0, max_height: float = 0.02, density: float = 1.0, extent: float = 3.0,
               **kw: Any) -> TerrainSpec:
        """Seeded random boxes: identical for the same parameters and seed."""
        return cls(kind="random", seed=seed, max_height=max_height, density=density, extent=extent, **kw)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TerrainSpec:
        """Build from a plain mapping (scenario YAML), e.g. ``{"kind": "paper", "radius": 1.5}``.

        Raises :class:`TerrainError` naming the unknown or invalid field.
        """
        if not isinstance(d, dict):
            raise TerrainError("", f"expected a mapping, got {type(d).__name__}")
        names = {f.name: f for f in fields(cls) if f.init}
        kw: dict[str, Any] = {}
        for key, value in d.items():
            if key not in names:
                raise TerrainError(str(key), f"unknown field {key!r} (known: {', '.join(sorted(names))})")
            default = names[key].default
            if value is None and key in OPTIONAL:
                kw[key] = None
                continue
            if isinstance(default, str):
                if not isinstance(value, str):
                    raise TerrainError(key, f"expected a string, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, int | float):
                raise TerrainError(key, f"expected {'an integer' if isinstance(default, int) else 'a number'}, "
                                        f"got {value!r}")
            elif isinstance(default, int):
                if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
                    raise TerrainError(key, f"expected an integer, got {value!r}")
                value = int(value)
            else:
                try:
                    value = float(value)
                except OverflowError:
                    raise TerrainError(key, f"expected a number a float can hold, got {value!r}") from None
            kw[key] = value
        try:
            return cls(**kw)
        except TerrainError as e:
            if e.field != "friction_static" or "friction_static" in d:
                raise
            raise TerrainError(e.field, f"{e.message}, the default: the paper's static coefficient "
                                        f"{FRICTION_STATIC:g}; give friction_static (at least friction) too, or null "
                                        "for one coefficient", e.causes) from None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain mapping (round-trips through :meth:`from_dict`)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.init}

    def boxes(self) -> list[Box]:
        """The irregularities this description asks for (the ground plane excluded)."""
        return list(self._boxes)

    def circle_center(self) -> tuple[float, float]:
        """Centre of the paper's path circle: (0, direction·radius)."""
        return (0.0, self.direction * self.radius)


def _check(s: TerrainSpec) -> None:
    def length(name: str, low: float = 0.0, strict: bool = True) -> None:
        v = getattr(s, name)
        if not (math.isfinite(v) and (v > low if strict else v >= low) and v <= MAX_LENGTH):
            bound = f"> {low:g}" if strict else f">= {low:g}"
            raise TerrainError(name, f"must be a finite length {bound} and <= {MAX_LENGTH:g} m, got {v!r}")

    if s.kind not in KINDS:
        raise TerrainError("kind", f"must be one of {', '.join(map(repr, KINDS))}, got {s.kind!r}")
    length("ground_size")
    if not (math.isfinite(s.friction) and 0 < s.friction <= MAX_FRICTION):
        raise TerrainError("friction", f"must be a Coulomb coefficient in (0, {MAX_FRICTION:g}], got {s.friction!r}")
    mu_s = s.friction_static
    if mu_s is not None and not (math.isfinite(mu_s) and s.friction <= mu_s <= MAX_FRICTION):
        raise TerrainError("friction_static", f"must be a Coulomb coefficient in [friction = {s.friction:g}, "
                                              f"{MAX_FRICTION:g}] (static >= dynamic), got {mu_s!r}")
    if s.contact_solver not in CONTACT_SOLVERS:
        raise TerrainError("contact_solver", f"must be 'nsgs' (the default) or 'dantzig', got {s.contact_solver!r}")
    if s.kind == "paper":
        for name in ("radius", "bump_length", "bump_width", "bump_run"):
            length(name)
        if not 1 <= s.bump_steps <= 20:
            raise TerrainError("bump_steps", f"must be an integer in 1..20, got {s.bump_steps!r}")
        if s.direction not in (1, -1):
            raise TerrainError("direction", f"must be +1 (left) or -1 (right), got {s.direction!r}")
        if not math.isfinite(s.first_angle):
            raise TerrainError("first_angle", f"must be finite, got {s.first_angle!r}")
        if not (math.isfinite(s.bump_scale) and 0 < s.bump_scale <= MAX_BUMP_SCALE):
            raise TerrainError("bump_scale", f"must be a factor in (0, {MAX_BUMP_SCALE:g}] on the paper's bump "
                                             f"heights, got {s.bump_scale!r}")
    if s.kind == "random":
        if s.seed < 0:
            raise TerrainError("seed", f"must be an integer >= 0, got {s.seed!r}")
        for name in ("max_height", "extent", "min_size", "max_size"):
            length(name)
        length("clear_radius", strict=False)
        if not (math.isfinite(s.density) and s.density >= 0):
            raise TerrainError("density", f"must be >= 0 boxes per m², got {s.density!r}")
        if s.min_size > s.max_size:
            raise TerrainError("min_size", f"{s.min_size} exceeds max_size {s.max_size}")
        if s.density * (2 * s.extent) ** 2 > 100000:
            raise TerrainError("density", f"{s.density} over extent {s.extent} asks for too many boxes")
    if s.kind != "flat":
        causes = ("radius", "bump_width") if s.kind == "paper" else ("extent", "max_size")
        reach = s.radius * 2 + s.bump_width if s.kind == "paper" else s.extent + s.max_size
        if reach > s.ground_size / 2:
            sizes = ", ".join(f"{c} {getattr(s, c):g} m" for c in causes)
            raise TerrainError("ground_size", f"the {s.ground_size:g} m ground does not cover the terrain ({sizes}: "
                                              f"ground_size needs > {2 * reach:g} m)", causes)


def _make_boxes(s: TerrainSpec) -> list[Box]:
    if s.kind == "paper":
        return _paper_boxes(s)
    if s.kind == "random":
        return _random_boxes(s)
    return []


def _paper_boxes(s: TerrainSpec) -> list[Box]:
    cx, cy = s.circle_center()
    # Polar angle (about the circle centre) of the start point, and sense of travel (+1 CCW).
    start = -s.direction * math.pi / 2
    out: list[Box] = []
    for i, h0 in enumerate(PAPER_BUMP_HEIGHTS):
        h = h0 * s.bump_scale  # bump_scale 1: the paper's heights, bit for bit
        # First bump 'first_angle' of travel after the start; the rest follow clockwise (decreasing polar angle).
        phi = start + s.direction * s.first_angle - i * math.pi / 2
        x, y = cx + s.radius * math.cos(phi), cy + s.radius * math.sin(phi)
        yaw = _wrap(phi + math.pi / 2)
        n = s.bump_steps
        for k in range(n, 0, -1):  # top layer first: the stated footprint and height
            grow = 2 * (n - k) * s.bump_run
            top = h * k / n
            out.append(((x, y, top / 2), (s.bump_length + grow, s.bump_width + grow, top), yaw))
    return out


def _random_boxes(s: TerrainSpec) -> list[Box]:
    rng = np.random.default_rng(s.seed)
    n = int(round(s.density * (2 * s.extent) ** 2))
    out: list[Box] = []
    tries = 0
    while len(out) < n and tries < 20 * n + 20:
        tries += 1
        x, y = rng.uniform(-s.extent, s.extent, 2)
        sx, sy = rng.uniform(s.min_size, s.max_size, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        h = rng.uniform(0.1 * s.max_height, s.max_height)
        if math.hypot(x, y) < s.clear_radius + 0.5 * math.hypot(sx, sy):
            continue
        out.append(((float(x), float(y), float(h) / 2), (float(sx), float(sy), float(h)), float(yaw)))
    return out


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def height_at_boxes(boxes: list[Box], x: float, y: float) -> float:
    """Top height of the terrain at (x, y): the highest box whose footprint contains the point, else 0."""
    top = 0.0
    for (cx, cy, cz), (sx, sy, sz), yaw in boxes:
        dx, dy = x - cx, y - cy
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * dx + s * dy, -s * dx + c * dy
        if abs(u) <= sx / 2 and abs(v) <= sy / 2:
            top = max(top, cz + sz / 2)
    return top


GRID_CELL = 1.0
"""Smallest side of a :class:`BoxGrid` cell (m); a sparse field gets cells of about one box each."""


class BoxGrid:
    """A uniform grid over the boxes' footprints (their axis-aligned bounding boxes in x, y), for the plant's
    cropped collision set (:meth:`~quadturn.plant.Plant._crop`, native.c's ``crop``, which reads these arrays).

    ``aabb``: (n, 4) float64 ``xmin, ymin, xmax, ymax`` per box; the cells ``nx`` x ``ny`` of side ``cell`` from
    (``x0``, ``y0``); ``start`` (nx ny + 1) and ``items``: cell ``c`` (= ix ny + iy) lists the boxes
    ``items[start[c]:start[c + 1]]`` (ascending) whose bounding box overlaps it. Memory: a few numbers per box and
    at most about one cell per box, whatever the field's extent.
    """

    def __init__(self, boxes: list[Box], cell: float = GRID_CELL):
        n = len(boxes)
        arr = np.array([(c[0], c[1], s[0], s[1], yaw) for c, s, yaw in boxes], dtype=float).reshape(n, 5)
        ca, sa = np.abs(np.cos(arr[:, 4])), np.abs(np.sin(arr[:, 4]))
        hx = 0.5 * (ca * arr[:, 2] + sa * arr[:, 3])
        hy = 0.5 * (sa * arr[:, 2] + ca * arr[:, 3])
        self.aabb = np.ascontiguousarray(np.stack([arr[:, 0] - hx, arr[:, 1] - hy, arr[:, 0] + hx, arr[:, 1] + hy],
                                                  axis=1))
        lo = self.aabb[:, :2].min(axis=0) if n else np.zeros(2)
        hi = self.aabb[:, 2:].max(axis=0) if n else np.zeros(2)
        self.x0, self.y0 = float(lo[0]), float(lo[1])
        self.cell = float(max(cell, math.sqrt(float(np.prod(hi - lo)) / n) if n else cell))
        self.nx, self.ny = (int(v) for v in np.floor((hi - lo) / self.cell) + 1)
        ix0, iy0 = self._index(self.aabb[:, 0], self.nx, self.x0), self._index(self.aabb[:, 1], self.ny, self.y0)
        ix1, iy1 = self._index(self.aabb[:, 2], self.nx, self.x0), self._index(self.aabb[:, 3], self.ny, self.y0)
        cells, items = [], []
        for dx in range(int((ix1 - ix0).max(initial=0)) + 1):
            for dy in range(int((iy1 - iy0).max(initial=0)) + 1):
                on = (ix0 + dx <= ix1) & (iy0 + dy <= iy1)
                cells.append(((ix0 + dx) * self.ny + iy0 + dy)[on])
                items.append(np.flatnonzero(on))
        cell_of = np.concatenate(cells) if cells else np.zeros(0, dtype=np.int64)
        box_of = np.concatenate(items) if items else np.zeros(0, dtype=np.int64)
        order = np.lexsort((box_of, cell_of))
        self.items = np.ascontiguousarray(box_of[order], dtype=np.int64)
        self.start = np.zeros(self.nx * self.ny + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell_of, minlength=self.nx * self.ny), out=self.start[1:])

    def _index(self, v: np.ndarray, n: int, origin: float) -> np.ndarray:
        return np.clip(np.floor((v - origin) / self.cell), 0, n - 1).astype(np.int64)

    def query(self, x0: float, y0: float, x1: float, y1: float) -> list[int]:
        """The boxes (ascending) whose bounding box overlaps the square [x0, x1] x [y0, y1] (native.c's ``query``,
        the same comparisons)."""
        if not len(self.aabb):
            return []
        c = self.cell
        i0 = min(max(math.floor((x0 - self.x0) / c), 0), self.nx - 1)
        i1 = min(max(math.floor((x1 - self.x0) / c), 0), self.nx - 1)
        j0 = min(max(math.floor((y0 - self.y0) / c), 0), self.ny - 1)
        j1 = min(max(math.floor((y1 - self.y0) / c), 0), self.ny - 1)
        st, ny = self.start, self.ny
        cand = np.concatenate([self.items[st[i * ny + j0]: st[i * ny + j1 + 1]] for i in range(i0, i1 + 1)])
        a = self.aabb[cand]
        hit = (a[:, 0] <= x1) & (a[:, 2] >= x0) & (a[:, 1] <= y1) & (a[:, 3] >= y0)
        return np.unique(cand[hit]).tolist()


class Terrain:
    """A :class:`TerrainSpec` built into an immobile DART skeleton: one body holding the ground box and, per terrain
    box, a box ShapeNode made when :meth:`node` first asks for it (issue 34: the plant's cropped collision set asks
    only for the boxes near the robot; :meth:`build_all` makes every one, as ``lazy=False`` does at once).

    :meth:`boxes` and :meth:`height_at` read the boxes' arrays, the same numbers DART reads back from a built shape
    (its world transform, the yaw from its rotation: tests/test_crop.py compares them).
    """

    BUMP_COLOR = (0.75, 0.55, 0.35)

    def __init__(self, spec: TerrainSpec, friction_shapes: float | None = None, lazy: bool = False):
        import dartpy as dart

        self._dart = dart
        self.spec = spec
        self.skeleton = dart.dynamics.Skeleton("terrain")
        _, body = self.skeleton.createWeldJointAndBodyNodePair()
        body.setName("terrain")
        self.body = body
        if friction_shapes is None:  # with a static coefficient the feet's shapes choose per step (Plant)
            friction_shapes = spec.friction if spec.friction_static is None else spec.friction_static
        self._mu = friction_shapes
        g = spec.ground_size
        self.ground = self._add("ground", ((0.0, 0.0, -0.05), (g, g, 0.1), 0.0), (0.55, 0.6, 0.55))
        self._spec_boxes = spec.boxes()
        self.bump_nodes: list[Any] = [None] * len(self._spec_boxes)
        """Each box's ShapeNode, None until :meth:`node` made it."""
        self.skeleton.setMobile(False)
        self._boxes = [(c, size, _wrap(yaw)) for c, size, yaw in self._spec_boxes]
        self._grid: BoxGrid | None = None
        if not lazy:
            self.build_all()

    def node(self, i: int):
        """Box ``i``'s ShapeNode (collision, dynamics and visual aspects), made on first use."""
        sn = self.bump_nodes[i]
        if sn is None:
            sn = self.bump_nodes[i] = self._add(f"bump_{i}", self._spec_boxes[i], self.BUMP_COLOR)
        return sn

    def build_all(self) -> None:
        """Make every box's ShapeNode, by index."""
        for i in range(len(self.bump_nodes)):
            self.node(i)

    @property
    def built(self) -> int:
        """How many boxes have a ShapeNode."""
        return sum(sn is not None for sn in self.bump_nodes)

    def _add(self, name, box: Box, color):
        dart = self._dart
        (cx, cy, cz), size, yaw = box
        sn = self.body.createShapeNode(dart.dynamics.BoxShape(np.array(size, dtype=float)))
        sn.setName(name)
        sn.createVisualAspect().setColor(np.array(color, dtype=float))
        sn.createCollisionAspect()
        sn.createDynamicsAspect().setFrictionCoeff(self._mu)
        T = dart.math.Isometry3()
        c, s = math.cos(yaw), math.sin(yaw)
        T.set_rotation(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))
        T.set_translation(np.array([cx, cy, cz]))
        sn.setRelativeTransform(T)
        return sn

    @staticmethod
    def read(sn) -> Box:
        """``(center_xyz, size_xyz, yaw)`` of a built box as DART holds it."""
        T = sn.getWorldTransform()
        R = T.rotation()
        c = tuple(float(v) for v in T.translation())
        size = tuple(float(v) for v in sn.getShape().getSize())
        return (c, size, float(math.atan2(R[1, 0], R[0, 0])))  # type: ignore[return-value]

    def boxes(self) -> list[Box]:
        """Irregularities as DART builds them: ``(center_xyz, size_xyz, yaw)``; the ground (top face z = 0) excluded."""
        return list(self._boxes)

    def grid(self) -> BoxGrid:
        """The :class:`BoxGrid` of the built boxes (made once)."""
        if self._grid is None:
            self._grid = BoxGrid(self._boxes)
        return self._grid

    def height_at(self, x: float, y: float) -> float:
        """Terrain top height at (x, y) from the built boxes (0 on bare ground)."""
        return height_at_boxes(self._boxes, x, y)

    def ground_top(self) -> float:
        """World z of the ground box's top face, read from DART."""
        return self.read(self.ground)[0][2] + self.ground.getShape().getSize()[2] / 2
