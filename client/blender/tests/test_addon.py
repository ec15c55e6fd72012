"""The Blender add-on, headless (bpy as a Python module) against a real motionmapd:
register it, connect, pick a key from an icon, search, import a segment as an action and
check its frame range, then use the imported armature's current pose as a key.

Run with a Python that has `bpy` and the motionmap client installed (see the README):
    MOTIONMAP_DAEMON=target/debug/motionmapd python -m pytest client/blender/tests
"""

from __future__ import annotations

import pathlib
import sys

import pytest

bpy = pytest.importorskip("bpy")

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1] / "python" / "tests"))

import motionmap  # noqa: E402
import motionmap_blender  # noqa: E402
from conftest import Daemon  # noqa: E402


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    d = Daemon(tmp_path_factory.mktemp("blender"))
    with motionmap.Client(d.target) as c:
        d.wait_settled(c)
    yield d
    d.stop()


@pytest.fixture(scope="module")
def addon():
    motionmap_blender.register()
    yield motionmap_blender
    motionmap_blender.unregister()


def test_connect_search_import(daemon, addon):
    scene = bpy.context.scene
    s = scene.motionmap
    s.server = daemon.target
    assert bpy.ops.motionmap.connect() == {"FINISHED"}, s.message
    assert s.connected and s.generation >= 1 and len(s.icons) >= 2
    for icon in s.icons:
        image = bpy.data.images[icon.image]
        assert image.size[0] > 0 and image.packed_file is not None

    # The panel shows the overview level's icons (nodes frames map to), not the paper's
    # finest clusters (whose icons can be nodes no frame maps to).
    with motionmap.Client(daemon.target) as c:
        overview = c.map().levels[0]
    assert [icon.node for icon in s.icons] == overview.icons
    assert [icon.label for icon in s.icons] == list(range(overview.clusters))

    first = s.icons[0].node
    assert bpy.ops.motionmap.add_key(node=first) == {"FINISHED"}
    assert s.keys == str(first)
    s.threshold = 1.0
    s.limit = 20
    assert bpy.ops.motionmap.search() == {"FINISHED"}, s.message
    assert 1 <= len(s.results) <= 20, s.message
    item = s.results[0]

    scene.frame_current = 1
    assert bpy.ops.motionmap.import_segment(index=0) == {"FINISHED"}, s.message
    arm = bpy.data.objects[f"{pathlib.Path(item.file).stem}_{item.start}-{item.end}"]
    assert arm.type == "ARMATURE"
    action = arm.animation_data.action
    first_frame, last_frame = action.frame_range
    assert (int(first_frame), int(last_frame)) == (1, 1 + item.end - item.start), (
        tuple(action.frame_range),
        item.start,
        item.end,
    )

    # The imported armature's current frame as a key: the node of that take's frame.
    bpy.ops.motionmap.clear_keys()
    for o in bpy.context.selected_objects:
        o.select_set(False)
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    scene.frame_current = 1
    assert bpy.ops.motionmap.key_from_pose() == {"FINISHED"}, s.message
    with motionmap.Client(daemon.target) as c:
        expected = c.locate(item.file, item.start).node
    assert s.keys == str(expected)


def test_errors_are_reported_not_raised(daemon, addon):
    s = bpy.context.scene.motionmap
    s.server = daemon.target
    s.keys = ""
    with pytest.raises(RuntimeError, match="no key postures"):
        bpy.ops.motionmap.search()
    assert "no key postures" in s.message
