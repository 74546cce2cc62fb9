"""Every kind of bad scene raises a ValueError whose message starts with the bad key."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest

from squishy_env.physics import Scene, load_scene
from squishy_env.physics.contacts import CONTACT_STAGES
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.scene import read_yaml
from tests.physics import helpers as H

TRIANGLE = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]


def _good() -> dict:
    return H.scene(
        [
            H.polygon("tri", TRIANGLE),
            H.rectangle("box", (3.0, 3.0), (0.5, 0.5)),
            H.blob("blob", (5.0, 3.0)),
            H.balloon("balloon", (7.0, 3.0)),
        ],
        gravity=[0.0, -9.81],
        statics=[{"name": "shelf", "box": {"center": [3.0, 1.0], "size": [2.0, 0.2]}}],
    )


def _with(path: str, value) -> dict:
    """The good scene with the item at `path` (like 'bodies[1].mass') set to `value`."""
    spec = copy.deepcopy(_good())
    keys = re.findall(r"[^.\[\]]+", path)
    target = spec
    for key in keys[:-1]:
        target = target[int(key)] if key.isdigit() else target[key]
    last = keys[-1]
    target[int(last) if last.isdigit() else last] = value
    return spec


def test_the_good_scene_is_good():
    world = Scene(_good()).build(2)
    assert world.model.num_bodies == 4


VALID_EFFECTS = [*FORCE_STAGES, *CONTACT_STAGES]

BAD = [
    # (spec, regex the message must match from its start)
    pytest.param(
        {**_good(), "colour": "red"}, r"scene: unknown key 'colour'", id="unknown top-level key"
    ),
    pytest.param(
        _with("bodies[1].colour", "red"),
        r"bodies\[1\]: unknown key 'colour'",
        id="unknown body key",
    ),
    pytest.param(
        _with("bodies[1].radius", 0.3),
        r"bodies\[1\]: unknown key 'radius'",
        id="key of another builder",
    ),
    pytest.param(
        {**_good(), "arena": {"depth": 3}}, r"arena: unknown key 'depth'", id="unknown arena key"
    ),
    pytest.param(
        _with("statics[0].shape", "box"),
        r"statics\[0\]: unknown key 'shape'",
        id="unknown static key",
    ),
    pytest.param(
        _with("bodies[0].mass", -1.0),
        r"bodies\[0\]\.mass: must be >= 1e-09, got -1",
        id="negative mass",
    ),
    pytest.param(
        _with("bodies[2].mass", 0), r"bodies\[2\]\.mass: must be >= 1e-09, got 0", id="zero mass"
    ),
    pytest.param(
        _with("bodies[0].mass", float("nan")), r"bodies\[0\]\.mass: must be finite", id="nan mass"
    ),
    pytest.param(
        _with("bodies[1].stiffness", float("inf")),
        r"bodies\[1\]\.stiffness: must be finite",
        id="inf stiffness",
    ),
    pytest.param({**_good(), "dt": float("nan")}, r"dt: must be finite", id="nan dt"),
    pytest.param({**_good(), "dt": float("inf")}, r"dt: must be finite", id="inf dt"),
    pytest.param(
        {**_good(), "gravity": [0.0, float("nan")]},
        r"gravity\[1\]: must be finite",
        id="nan gravity",
    ),
    pytest.param(
        _with("bodies[1].velocity", [float("-inf"), 0]),
        r"bodies\[1\]\.velocity\[0\]: must be finite",
        id="infinite velocity",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [1, float("nan")], [0, 1]]),
        r"bodies\[0\]\.vertices\[1\]\[1\]: must be finite",
        id="nan vertex",
    ),
    pytest.param(
        _with("statics[0].box.center", [float("nan"), 1.0]),
        r"statics\[0\]\.box\.center\[0\]: must be finite",
        id="nan static centre",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [1, 0]]),
        r"bodies\[0\]\.vertices: must list at least 3 vertices",
        id="polygon of 2 vertices",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [1, 0], [1, 1], [1, 0]]),
        r"bodies\[0\]\.vertices: vertices \d+ and \d+ coincide",
        id="coincident vertices",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [1, 0], [2.5, 0]]),
        r"bodies\[0\]\.vertices: outline has zero area",
        id="collinear vertices",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [2, 2], [2, 0], [0, 1]]),
        r"bodies\[0\]\.vertices: outline crosses itself",
        id="self-crossing polygon",
    ),
    pytest.param(
        _with("statics[0]", {"polygon": [[0, 5], [2, 7], [2, 5], [0, 6]]}),
        r"statics\[0\]\.polygon: outline crosses itself",
        id="self-crossing static",
    ),
    pytest.param(
        {
            **_good(),
            "statics": [
                {"name": "a", "box": {"center": [0, 0], "size": [1, 1]}},
                {"name": "b", "box": {"center": [0, 0], "size": [1, 1]}},
            ],
        },
        r"statics: colliders 'a' and 'b' overlap",
        id="identical statics",
    ),
    pytest.param(
        {
            **_good(),
            "statics": [
                {"name": "a", "box": {"center": [0, 0], "size": [4, 4]}},
                {"name": "b", "box": {"center": [0.5, 0], "size": [1, 1], "angle": 0.3}},
            ],
        },
        r"statics: colliders 'a' and 'b' overlap",
        id="nested statics",
    ),
    pytest.param(
        {
            **_good(),
            "statics": [
                {"name": "a", "box": {"center": [0, 0], "size": [2, 2]}},
                {"name": "b", "polygon": [[0.5, 0.5], [3, 0.5], [3, 3]]},
            ],
        },
        r"statics: colliders 'a' and 'b' overlap",
        id="crossing statics",
    ),
    pytest.param(
        {
            **_good(),
            "arena": {"width": 10.0},
            "statics": [{"name": "shelf", "box": {"center": [3, 0], "size": [2, 0.2]}}],
        },
        r"statics: colliders 'shelf' and 'floor' overlap",
        id="static in the arena floor",
    ),
    pytest.param(
        {**_good(), "integrator": "leapfrog"},
        r"integrator: unknown integrator 'leapfrog'; valid integrators: "
        + re.escape(str(sorted(INTEGRATORS))),
        id="unknown integrator",
    ),
    pytest.param(
        {**_good(), "effects": ["gravity", "magic"]},
        r"effects: unknown effect 'magic'; valid effects: " + re.escape(str(VALID_EFFECTS)),
        id="unknown effect",
    ),
    pytest.param(
        _with("bodies[0].builder", "blobby"),
        r"bodies\[0\]\.builder: must be one of "
        + re.escape(str(["polygon", "pressure_ring", "rectangle", "ring_blob"]))
        + ", got 'blobby'",
        id="unknown builder",
    ),
    pytest.param(
        _with("bodies[0]", {"vertices": TRIANGLE}),
        r"bodies\[0\]\.builder: must be one of",
        id="missing builder",
    ),
    pytest.param(
        _with("bodies[0].mass", "1.0"),
        r"bodies\[0\]\.mass: must be a number, got '1.0'",
        id="string mass",
    ),
    pytest.param(
        _with("bodies[0].mass", True),
        r"bodies\[0\]\.mass: must be a number, got True",
        id="boolean mass",
    ),
    pytest.param(
        _with("bodies[1].stiffness", [500.0]),
        r"bodies\[1\]\.stiffness: must be a number",
        id="list stiffness",
    ),
    pytest.param(
        {**_good(), "substeps": 8.0}, r"substeps: must be an integer, got 8.0", id="float substeps"
    ),
    pytest.param({**_good(), "substeps": 0}, r"substeps: must be >= 1, got 0", id="zero substeps"),
    pytest.param({**_good(), "dt": 0.0}, r"dt: must be > 0", id="zero dt"),
    pytest.param(
        _with("bodies[1].center", "3, 3"),
        r"bodies\[1\]\.center: must be a pair \[x, y\]",
        id="string centre",
    ),
    pytest.param(
        {**_good(), "gravity": [0, -9.81, 0]}, r"gravity: must be a pair", id="3-vector gravity"
    ),
    pytest.param(
        {**_good(), "bodies": {"name": "x"}},
        r"bodies: must be a non-empty list",
        id="bodies not a list",
    ),
    pytest.param({**_good(), "bodies": []}, r"bodies: must be a non-empty list", id="no bodies"),
    pytest.param(
        _with("bodies[0]", "triangle"), r"bodies\[0\]: must be a mapping", id="body not a mapping"
    ),
    pytest.param(
        {**_good(), "statics": {"box": {}}}, r"statics: must be a list", id="statics not a list"
    ),
    pytest.param(
        {**_good(), "effects": "gravity"},
        r"effects: must be a list of effect names",
        id="effects not a list",
    ),
    pytest.param(
        _with("bodies[1].restitution", 1.5),
        r"bodies\[1\]\.restitution: must be <= 1",
        id="restitution above 1",
    ),
    pytest.param(
        _with("bodies[1].friction", -0.1),
        r"bodies\[1\]\.friction: must be >= 0",
        id="negative friction",
    ),
    pytest.param(
        _with("bodies[1].rolling_resistance", -0.1),
        r"bodies\[1\]\.rolling_resistance: must be >= 0",
        id="negative rolling resistance",
    ),
    pytest.param(
        _with("bodies[1].damping", -2.0),
        r"bodies\[1\]\.damping: must be >= 0",
        id="negative damping",
    ),
    pytest.param(
        {**_good(), "restitution_threshold": -1.0},
        r"restitution_threshold: must be >= 0",
        id="negative threshold",
    ),
    pytest.param({**_good(), "drag": -0.5}, r"drag: must be >= 0", id="negative drag"),
    pytest.param(
        _with("bodies[1].size", [0.5, 0.0]),
        r"bodies\[1\]\.size: both sides must be > 0",
        id="zero rectangle side",
    ),
    pytest.param(
        _with("bodies[2].points", 2), r"bodies\[2\]\.points: must be >= 3", id="ring of 2 points"
    ),
    pytest.param(
        _with("bodies[2].radius", 0.0), r"bodies\[2\]\.radius: must be > 0", id="zero radius"
    ),
    pytest.param(
        _with("bodies[3].pressure", 0.0),
        r"bodies\[3\]\.pressure: must be >= 1e-09",
        id="zero pressure",
    ),
    pytest.param(
        _with("bodies[3].min_area_fraction", 2.0),
        r"bodies\[3\]\.min_area_fraction: must be <= 1",
        id="min area above 1",
    ),
    pytest.param(
        _with("bodies[1].pinned", [4]),
        r"bodies\[1\]\.pinned: must list point indices in \[0, 4\)",
        id="pinned out of range",
    ),
    pytest.param(
        _with("bodies[1].pinned", 0),
        r"bodies\[1\]\.pinned: must list point indices",
        id="pinned not a list",
    ),
    pytest.param(
        _with("bodies[1].pinned", [True]),
        r"bodies\[1\]\.pinned: must list point indices",
        id="pinned boolean",
    ),
    pytest.param(
        _with("bodies[1]", {"builder": "rectangle"}),
        r"bodies\[1\]\.center: required",
        id="missing centre",
    ),
    pytest.param(
        _with("bodies[0]", {"builder": "polygon"}),
        r"bodies\[0\]\.vertices: required",
        id="missing vertices",
    ),
    pytest.param(
        _with("statics[0].polygon", TRIANGLE),
        r"statics\[0\]: give exactly one of 'box' or 'polygon'",
        id="static box and polygon",
    ),
    pytest.param(
        _with("statics[0].box", {"center": [0, 0]}),
        r"statics\[0\]\.box: needs 'center' and 'size'",
        id="static box without size",
    ),
    pytest.param(
        _with("bodies[1].name", "tri"), r"bodies: names must be unique", id="duplicate names"
    ),
    pytest.param(
        {**_good(), "statics": [], "arena": {"width": -10.0}},
        r"arena\.width: must be > 0",
        id="negative arena",
    ),
    pytest.param(
        {**_good(), "bodies": [H.blob("b", (5, 3))], "effects": ["pressure"]},
        r"effects: 'pressure' is declared but no body is a pressure_ring",
        id="pressure without a balloon",
    ),
]


def test_valid_effect_names_are_listed_in_the_unknown_effect_message():
    with pytest.raises(ValueError) as info:
        Scene({**_good(), "effects": ["magic"]})
    for name in VALID_EFFECTS:
        assert repr(name) in str(info.value)


def test_overlapping_static_polygons_are_refused_whatever_vertex_they_start_at():
    # [0, 2] x [0, 2] and [0, 2] x [1, 3] overlap in [0, 2] x [1, 2]: no two edges cross
    # at a single interior point, so the overlap must come from the interior probes.
    lower = [[0, 0], [2, 0], [2, 2], [0, 2]]
    upper = [[0, 1], [2, 1], [2, 3], [0, 3]]
    for start in range(4):
        rotated = upper[start:] + upper[:start]
        spec = {
            **_good(),
            "statics": [{"name": "lower", "polygon": lower}, {"name": "upper", "polygon": rotated}],
        }
        with pytest.raises(ValueError, match=r"^statics: colliders 'lower' and 'upper' overlap"):
            Scene(spec)


def test_touching_static_colliders_are_allowed():
    spec = {
        **_good(),
        "statics": [
            {"name": "a", "box": {"center": [-10, 0], "size": [1, 1]}},
            {"name": "b", "box": {"center": [-9, 0], "size": [1, 1]}},
            {"name": "c", "polygon": [[-10.5, 0.5], [-9.5, 0.5], [-10, 1.5]]},
        ],
    }
    assert len(Scene(spec).statics) == 3


@pytest.mark.parametrize(
    ("spec", "pattern"),
    [
        (_with("bodies[0].builder", ["polygon"]), r"bodies\[0\]\.builder: must be one of"),
        ({**_good(), "integrator": ["semi_implicit_euler"]}, r"integrator: unknown integrator"),
    ],
    ids=["list builder", "list integrator"],
)
def test_unhashable_names_raise_a_value_error_naming_the_key(spec, pattern):
    with pytest.raises(ValueError, match="^" + pattern):
        Scene(spec)


def test_clockwise_polygons_are_accepted_and_made_counter_clockwise():
    spec = _with("bodies[0].vertices", TRIANGLE[::-1])
    world = Scene(spec).build()
    outline = world.layout.initial_positions[H.outline_of(world, "tri")]
    assert H.shoelace(outline) == pytest.approx(0.5)
    static = _with("statics[0]", {"polygon": [[0, 5], [0, 6], [1, 5]]})
    loop = Scene(static).build().model.static_vertices
    assert H.shoelace(loop) == pytest.approx(0.5)


# --- scene files --------------------------------------------------------------------------


def test_a_bad_yaml_file_raises_the_same_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "dt: 0.01\nbodies:\n  - {builder: rectangle, center: [0, 0], mass: -2}\n", "utf-8"
    )
    with pytest.raises(ValueError, match=r"^bodies\[0\]\.mass: must be >= 1e-09, got -2"):
        load_scene(path)


def test_yaml_nan_and_inf_are_refused(tmp_path):
    path = tmp_path / "nan.yaml"
    path.write_text("gravity: [0, .nan]\nbodies: [{builder: rectangle, center: [0, 0]}]\n")
    with pytest.raises(ValueError, match=r"^gravity\[1\]: must be finite"):
        load_scene(path)
    path.write_text("dt: .inf\nbodies: [{builder: rectangle, center: [0, 0]}]\n")
    with pytest.raises(ValueError, match=r"^dt: must be finite"):
        load_scene(path)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[1, 2, 3]\n", "must hold a mapping"),
        ("bodies: [\n", "not valid YAML"),
        ("", "must hold a mapping"),
    ],
)
def test_scene_files_that_are_not_mappings_are_refused(tmp_path, text, pattern):
    path = tmp_path / "odd.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern):
        load_scene(path)


def test_missing_scene_file_and_unknown_bundled_scene(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scene(tmp_path / "nowhere.yaml")
    with pytest.raises(
        ValueError, match=r"no bundled scene 'nowhere'; bundled scenes: \[.*'default'"
    ):
        load_scene("nowhere")


def test_scene_dict_is_not_modified_by_validation():
    spec = _good()
    before = copy.deepcopy(spec)
    Scene(spec).build()
    assert spec == before
    np.testing.assert_array_equal(
        Scene(spec).model()[1].initial_positions.shape, (4 + 3 + 25 + 16, 2)
    )


# --- limits: what the simulator can represent and step (docs/reliability.md) ---------------


def _ring(count: int, radius: float = 1.0) -> list[list[float]]:
    angles = 2.0 * np.pi * np.arange(count) / count
    return [[float(radius * np.cos(a)), float(radius * np.sin(a))] for a in angles]


def _blobs(count: int, points: int) -> list[dict]:
    """`count` ring blobs of `points` rim points, 1 m radius, 2.5 m apart."""
    return [H.blob(f"b{i}", (2.5 * i, 20.0), radius=1.0, points=points) for i in range(count)]


def _nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


LIMITS = [
    pytest.param(
        {**_good(), "substeps": 1_000_000_000},
        r"substeps: must be <= 4096, got 1000000000",
        id="a billion substeps",
    ),
    pytest.param(
        {**_good(), "dt": 1e-300},
        r"dt: must be >= 8e-06 s \(8 substeps of at least 1e-06 s\), got 1e-300",
        id="dt of 1e-300 s",
    ),
    pytest.param({**_good(), "dt": 2.0}, r"dt: must be <= 1, got 2", id="dt of 2 s"),
    pytest.param(
        _with("bodies[2].points", 1_000_000),
        r"bodies\[2\]\.points: must be <= 127, got 1000000",
        id="a million points",
    ),
    pytest.param(
        _with("bodies[2].points", 3000), r"bodies\[2\]\.points: must be <= 127", id="3000 points"
    ),
    pytest.param(
        _with("bodies[3].points", 129),
        r"bodies\[3\]\.points: must be <= 128, got 129",
        id="balloon of 129 points",
    ),
    pytest.param(
        _with("bodies[0].vertices", _ring(129)),
        r"bodies\[0\]\.vertices: must list at most 128 vertices, got 129",
        id="polygon of 129 vertices",
    ),
    pytest.param(
        _with("statics[0]", {"polygon": _ring(10_000)}),
        r"statics\[0\]\.polygon: must list at most 128 vertices, got 10000",
        id="static polygon of 10000 vertices",
    ),
    pytest.param(
        {**_good(), "bodies": [H.rectangle(f"r{i}", (i, 10.0)) for i in range(257)]},
        r"bodies: must list at most 256 bodies, got 257",
        id="257 bodies",
    ),
    pytest.param(
        {**_good(), "statics": [H.floor(-2.0 * i) | {"name": f"s{i}"} for i in range(257)]},
        r"statics: must list at most 256 static colliders, got 257",
        id="257 statics",
    ),
    pytest.param(
        {**_good(), "bodies": _blobs(17, 127)},
        r"bodies: must have at most 2048 points in all, got 2176",
        id="2176 points in all",
    ),
    pytest.param(
        {**_good(), "bodies": _blobs(9, 127), "substeps": 4096},
        r"substeps: 4096 substeps of 1152 points are 4,718,592 point-substeps per step; "
        r"at most 4,194,304",
        id="too costly a step",
    ),
    pytest.param(
        H.scene([H.blob("b", (0, 0), mass=0.01, stiffness=1e8)], dt=1e-3, substeps=1),
        r"substeps: .* it needs substeps >= 1805, a substep shorter than 1e-06 s",
        id="stable only below a microsecond",
    ),
    pytest.param(
        _with("bodies[0].mass", 10**400),
        r"bodies\[0\]\.mass: must be <= 1e\+09, got 1\.000e\+400",
        id="400-digit mass",
    ),
    pytest.param(
        _with("bodies[0].mass", -(10**5000)),
        r"bodies\[0\]\.mass: must be >= 1e-09, got -1\.000e\+5000",
        id="5000-digit mass",
    ),
    pytest.param(
        _with("bodies[0].mass", 1e-320),
        r"bodies\[0\]\.mass: must be >= 1e-09, got 9\.99989e-321",
        id="subnormal mass",
    ),
    pytest.param(
        _with("bodies[2].radius", 1e300),
        r"bodies\[2\]\.radius: must be <= 1e\+06, got 1e\+300",
        id="radius of 1e300 m",
    ),
    pytest.param(
        _with("bodies[1].center", [1e7, 3.0]),
        r"bodies\[1\]\.center\[0\]: must be <= 1e\+06",
        id="centre 1e7 m out",
    ),
    pytest.param(
        _with("bodies[1].size", [0.5, 2e6]),
        r"bodies\[1\]\.size\[1\]: must be <= 1e\+06",
        id="box 2e6 m tall",
    ),
    pytest.param(
        _with("bodies[0].vertices", [[0, 0], [1e7, 0], [0, 1]]),
        r"bodies\[0\]\.vertices\[1\]\[0\]: must be <= 1e\+06",
        id="vertex 1e7 m out",
    ),
    pytest.param(
        _with("statics[0].box.center", [3.0, -1e7]),
        r"statics\[0\]\.box\.center\[1\]: must be >= -1e\+06",
        id="static 1e7 m down",
    ),
    pytest.param(
        {**_good(), "arena": {"width": 1e7}}, r"arena\.width: must be <= 1e\+06", id="wide arena"
    ),
    pytest.param(
        _with("bodies[1].stiffness", 1e10),
        r"bodies\[1\]\.stiffness: must be <= 1e\+09",
        id="stiffness 1e10",
    ),
    pytest.param(
        _with("bodies[1].velocity", [0.0, -1e10]),
        r"bodies\[1\]\.velocity\[1\]: must be >= -1e\+09",
        id="speed 1e10",
    ),
    pytest.param(
        {**_good(), "gravity": [0.0, -1e300]}, r"gravity\[1\]: must be >= -1e\+09", id="gravity"
    ),
    pytest.param(
        _with("bodies[3].min_area_fraction", 1e-300),
        r"bodies\[3\]\.min_area_fraction: must be >= 1e-09",
        id="min area 1e-300",
    ),
    pytest.param(
        _with("bodies[0].name", ["tri"]),
        r"bodies\[0\]\.name: must be a string, got \['tri'\]",
        id="list name",
    ),
    pytest.param(
        _with("bodies[1]", {**H.rectangle("box", (3.0, 3.0)), 7: "seven", "colour": "red"}),
        r"bodies\[1\]: unknown key 'colour'",
        id="number key",
    ),
    pytest.param(
        _with("bodies[0].vertices", _nested(100_000)),
        r"bodies\[0\]\.vertices: must list at least 3 vertices \[\[x, y\], \.\.\.\], got \[\[\[",
        id="nested 100000 deep",
    ),
]


def test_the_largest_bodies_allowed_are_accepted():
    # One point under each limit that the tests above go over. Every point pinned (no
    # stiffest mode to solve for: the eigensolver is the slow part of the check).
    blobs = [{**blob, "pinned": list(range(128))} for blob in _blobs(16, 127)]
    assert Scene(H.scene(blobs)).num_points == 16 * 128 == 2048
    ring = {"pinned": list(range(128))}
    balloon = Scene(H.scene([H.balloon("balloon", (0.0, 0.0), points=128, **ring)]))
    polygon = Scene(H.scene([H.polygon("polygon", _ring(128), **ring)]))
    assert balloon.num_points == polygon.num_points == 128


# --- bodies start clear of the colliders and of each other ------------------------------------

ARENA = {"width": 10.0, "height": 7.5}

STARTS_INSIDE = [
    pytest.param(
        H.scene([H.blob("blob", (5.0, 0.33), radius=1.0)], arena=ARENA),
        r"bodies\[0\]: 'blob' starts inside static 'floor'",
        id="half inside the floor",
    ),
    pytest.param(
        H.scene([H.blob("a", (5.0, 3.0)), H.blob("b", (5.0, 3.0))]),
        r"bodies\[1\]: 'b' starts inside body 'a'",
        id="same centre",
    ),
    pytest.param(
        H.scene([H.blob("a", (5.0, 3.0)), H.blob("b", (5.999, 3.0))]),
        r"bodies\[1\]: 'b' starts inside body 'a'",
        id="1 mm into each other",
    ),
    pytest.param(
        H.scene(
            [H.rectangle("small", (0.3, 0.0), (0.2, 0.2))],
            statics=[{"name": "big", "box": {"center": [0.0, 0.0], "size": [2.0, 2.0]}}],
        ),
        r"bodies\[0\]: 'small' starts inside static 'big'",
        id="inside a static",
    ),
    pytest.param(
        H.scene(
            [H.blob("blob", (0.0, 0.0))],
            statics=[{"name": "peg", "box": {"center": [0.1, 0.0], "size": [0.2, 0.2]}}],
        ),
        r"bodies\[0\]: 'blob' starts inside static 'peg'",
        id="a static inside",
    ),
    pytest.param(
        # A plus sign: every vertex of each bar outside the other, only edges cross.
        H.scene(
            [
                H.rectangle("bar", (0.0, 0.0), (4.0, 0.2)),
                H.rectangle("post", (1.1, 0.5), (0.2, 5.0)),
            ]
        ),
        r"bodies\[1\]: 'post' starts inside body 'bar'",
        id="crossing bars",
    ),
    pytest.param(
        {**_good(), "statics": [], "arena": {"width": 10.0}, "bodies": [H.blob("x", (9.8, 3.0))]},
        r"bodies\[0\]: 'x' starts inside static 'right_wall'",
        id="into the arena wall",
    ),
]


@pytest.mark.parametrize(("spec", "pattern"), BAD + LIMITS + STARTS_INSIDE)
def test_bad_scene_raises_a_value_error_naming_the_key(spec, pattern):
    with pytest.raises(ValueError, match="^" + pattern) as info:
        Scene(spec)
    assert len(str(info.value)) < 300  # shortened, however big or deep the value


def test_bodies_that_start_touching_are_accepted():
    box = (0.4, 0.4)
    corner_up = 0.2 * np.sqrt(2.0)
    spec = H.scene(
        [
            H.rectangle("on_floor", (0.0, 0.2), box),
            H.rectangle("beside", (0.4, 0.2), box),
            H.rectangle("on_top", (0.0, 0.6), box),
            H.rectangle("on_its_corner", (2.0, corner_up), box, angle=np.pi / 4),
            H.blob("blob", (-2.0, 0.5)),
            H.polygon("apex_down", [(4.0, 0.0), (4.5, 1.0), (3.5, 1.0)]),
        ],
        statics=[H.floor()],
    )
    assert len(Scene(spec).bodies) == 6


@pytest.mark.parametrize("name", ["default", "boxes", "balloons"])
def test_every_bundled_scene_loads(name):
    assert load_scene(name).bodies


# --- YAML files: repeated keys, deep nesting, long integers ------------------------------------

BODY = "{builder: rectangle, center: [0, 0]}"


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            f"dt: 0.01\nsubsteps: 4\ndt: 0.02\nbodies: [{BODY}]\n",
            r"line 3: key 'dt' repeated \(first on line 1\)",
        ),
        (
            "bodies:\n  - {builder: rectangle, center: [0, 0], mass: 1, mass: 5}\n",
            r"line 2: bodies\[0\]: key 'mass' repeated \(first on line 2\)",
        ),
        (
            f"arena:\n  width: 10\n  height: 7\n  width: 12\nbodies: [{BODY}]\n",
            r"line 4: arena: key 'width' repeated \(first on line 2\)",
        ),
        (
            "bodies: [{builder: polygon, vertices: " + "[" * 10_000 + "]" * 10_000 + "}]\n",
            r"line 1: bodies\[0\]\.vertices(\[0\])+: nested more than 32 levels deep",
        ),
        (
            f"bodies: [{BODY}]\ngravity: [0, 1{'0' * 5000}]\n",
            r"line 2: an integer of 5001 digits",
        ),
    ],
    ids=["top-level key", "key of a body", "key of the arena", "nested 10000 deep", "long integer"],
)
def test_a_yaml_file_with_a_repeated_key_or_too_deep_is_refused_with_the_line(
    tmp_path, text, pattern
):
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match="^" + re.escape(str(path)) + ": " + pattern):
        load_scene(path)


def test_a_yaml_file_with_a_400_digit_mass_names_the_key(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(f"bodies: [{{builder: rectangle, center: [0, 0], mass: 1{'0' * 400}}}]\n")
    with pytest.raises(
        ValueError, match=r"^bodies\[0\]\.mass: must be <= 1e\+09, got 1\.000e\+400"
    ):
        load_scene(path)


def test_read_yaml_keeps_merge_keys_and_reads_any_document(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text(
        "base: &base {lr: 0.001, steps: 10}\nrun: {<<: *base, steps: 20}\nlist: [1, 2]\n"
    )
    assert read_yaml(path) == {
        "base": {"lr": 0.001, "steps": 10},
        "run": {"lr": 0.001, "steps": 20},
        "list": [1, 2],
    }


def test_read_yaml_refuses_what_is_not_a_yaml_text_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        read_yaml(tmp_path / "nowhere.yaml")
    with pytest.raises(ValueError, match="does not exist"):
        read_yaml(tmp_path)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00bodies")
    with pytest.raises(ValueError, match=r"binary\.yaml: cannot be read as UTF-8 text"):
        read_yaml(binary)


def test_a_static_its_user_places_is_not_checked_for_overlap():
    # A static the user moves into place in each world before stepping (World.place_static,
    # as SquishyDrop does its pad) is only a reference shape where the spec puts it.
    spec = {
        "bodies": [{"name": "crate", "builder": "rectangle", "center": [0.0, 0.0]}],
        "statics": [{"name": "pad", "box": {"center": [0.0, 0.0], "size": [1.0, 0.1]}}],
    }
    with pytest.raises(ValueError, match="'crate' starts inside static 'pad'"):
        Scene(spec)
    assert Scene(spec, placed_statics=["pad"]).placed_statics == {"pad"}
