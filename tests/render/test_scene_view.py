"""The offscreen renderer draws the scene, the avatar and collisions (real EGL)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from ctroad.render.camera import ChaseCamera
from ctroad.render.scene_view import Renderer, RendererClosed
from ctroad.scene.model import load_scene, scenes_dir
from ctroad.scene.obstacle import Obstacle
from ctroad.sim.runner import run_avatars

from .conftest import H, W
from .support import centre, red_mask, still


def _diff(a, b) -> float:
    return float(np.abs(a.astype(int) - b.astype(int)).mean())


def test_start_frame_shows_avatar_and_obstacles(renderer_a, open_renderer, scene_a, canned_frames):
    frame = canned_frames[0]
    image = still(renderer_a, frame)
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    renderer_a.show_avatar = False
    try:
        hidden = still(renderer_a, frame)
    finally:
        renderer_a.show_avatar = True
    assert _diff(centre(image), centre(hidden)) > 5, "the avatar should fill part of the image centre"
    empty = open_renderer(dataclasses.replace(scene_a, obstacles=()), overlay=False)
    assert _diff(image, still(empty, frame)) > 1, "the obstacles should be visible from the start"


def test_frames_at_different_times_differ(renderer_a, canned_frames):
    a = still(renderer_a, canned_frames[0])
    b = still(renderer_a, canned_frames[90])
    assert _diff(a, b) > 3


def test_colliding_frame_is_drawn_red(renderer_a, canned_frames):
    colliding = next(f for f in canned_frames if f.colliding)
    clear = canned_frames[0]
    assert not clear.colliding
    red = still(renderer_a, colliding)
    assert renderer_a.last_contacts, "a colliding canned frame should have contacts to colour"
    assert red_mask(red).sum() > 20, "the colliding body part and obstacle should be red"
    assert red_mask(still(renderer_a, clear)).sum() == 0
    assert renderer_a.last_contacts == []


def test_overlay_tags_collisions(open_renderer, scene_a, canned_frames):
    r = open_renderer(scene_a, overlay=True)
    colliding = next(f for f in canned_frames if f.colliding)
    corner = (slice(0, H // 6), slice(W // 2, W))
    # Red appears in the top right corner (the sky there has none) only when colliding.
    assert red_mask(still(r, colliding)[corner]).sum() > 10
    assert red_mask(still(r, canned_frames[0])[corner]).sum() == 0


def test_mesh_obstacle_is_drawn(open_renderer, scene_a, canned_frames):
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.4)
    pose = np.eye(4)
    pose[:3, 3] = [-0.5, 0.4, 2.0]
    mesh = Obstacle("ball", "mesh", pose, vertices=np.asarray(ball.vertices), faces=np.asarray(ball.faces))
    with_mesh = open_renderer(dataclasses.replace(scene_a, obstacles=(mesh,)), overlay=False)
    without = open_renderer(dataclasses.replace(scene_a, obstacles=()), overlay=False)
    changed = np.any(still(with_mesh, canned_frames[0]) != still(without, canned_frames[0]), axis=-1)
    assert changed.sum() > 50, "the mesh obstacle should cover some pixels"


def test_render_needs_open(scene_a, canned_frames):
    r = Renderer(scene_a, width=W, height=H)  # no GL work here
    with pytest.raises(RendererClosed, match="open"):
        r.render(canned_frames[0])
    with r:
        assert r.render(canned_frames[0]).shape == (H, W, 3)
    assert not r.is_open
    with pytest.raises(RendererClosed):
        r.render(canned_frames[0])


def test_msaa_option_renders_same_size(open_renderer, scene_a, canned_frames):
    r = open_renderer(scene_a, overlay=False, msaa=True)
    assert still(r, canned_frames[0]).shape == (H, W, 3)


def test_chase_camera_smooths_heading_noise():
    cam = ChaseCamera()
    rng = np.random.default_rng(0)
    yaws = []
    for k in range(120):
        pose = cam.update(k * 33_333_333, 0.0, k * 0.033, 0.05 * rng.standard_normal())
        yaws.append(np.arctan2(-pose[0, 2], -pose[2, 2]))  # the camera's viewing direction
    assert np.std(yaws[30:]) < 0.3 * 0.05
    # A jump back in time (a new run) snaps instead of gliding.
    pose = cam.update(0, 5.0, 5.0, np.pi / 2)
    assert np.allclose(-pose[:3, 2][[0, 2]] / np.linalg.norm(pose[:3, 2][[0, 2]]), [1.0, 0.0], atol=0.05)


def test_closing_one_renderer_leaves_the_others_working(renderer_a, scene_a, canned_frames):
    # pyrender's EGL teardown terminates the process-wide display; ours must not
    # while another renderer is open.
    before = still(renderer_a, canned_frames[0])
    with Renderer(scene_a, width=W, height=H, overlay=False) as other:
        other.render(canned_frames[0])
    assert np.array_equal(still(renderer_a, canned_frames[0]), before)


def test_a_moving_obstacle_is_drawn_where_it_is_at_the_frames_time(open_renderer, canned_frames):
    from ctroad.scene.model import load_scene, scenes_dir

    scene = load_scene(scenes_dir() / "moving_cart.yaml")
    moving = open_renderer(scene, overlay=False)
    standing = dataclasses.replace(canned_frames[0], colliding=False)
    at = {t: still(moving, dataclasses.replace(standing, time_ns=int(t * 1e9))) for t in (1.0, 4.0)}
    assert _diff(at[1.0], at[4.0]) > 1, "the cart crossed the view between 1 s and 4 s"
    # At 4 s it is drawn exactly as a cart standing where the scene puts it then.
    cart = scene.obstacles[0]
    placed = dataclasses.replace(scene, obstacles=(dataclasses.replace(cart, pose=cart.pose_at(4.0), motion=None),
                                                   *scene.obstacles[1:]))
    assert _diff(at[4.0], still(open_renderer(placed, overlay=False),
                                dataclasses.replace(standing, time_ns=4_000_000_000))) < 0.05


def test_another_avatar_is_drawn_where_its_frame_puts_it(open_renderer):
    """Two avatars meeting in the corridor: from behind the first, the second (its
    orange shirt) is in the picture ahead when its frame is given, and not without."""
    base = load_scene(scenes_dir() / "avatars_corridor.yaml")
    world = run_avatars(base, 5, 0, keep_frames=True, max_time_s=2.5)   # 2 m apart by then
    mine, theirs = world.avatars["a0"].frames[-1], world.avatars["a1"].frames[-1]
    r = open_renderer(base.for_avatar("a0"), others=("a1",), overlay=False)
    with_other = r.render(mine, {"a1": theirs.q}).astype(int)
    without = r.render(mine).astype(int)
    changed = np.abs(with_other - without).sum(axis=2) > 30
    assert changed.sum() > 40
    # what appeared is the orange shirt (through a see-through wall where one is between)
    redder = (with_other[..., 0] - with_other[..., 2])[changed].mean() - (without[..., 0] - without[..., 2])[changed].mean()
    assert redder > 20


def test_an_imported_humanoid_is_drawn_with_its_own_shapes_and_its_contacts_red(open_renderer, scene_a,
                                                                                renderer_a, canned_frames):
    """DeepMimic's humanoid (its URDF's spheres, capsules and boxes) through scene A with
    the canned swing: drawn, not as ctroad's avatar, and red where its own arm is in a post."""
    pytest.importorskip("pybullet_data")
    from ctroad.params import Params
    from ctroad.render.geometry import body_parts
    from ctroad.session.world import avatar_skeleton
    from ctroad.sim.runner import run_pass_test

    params = Params(skeleton="deepmimic_humanoid")
    humanoid = avatar_skeleton(params)
    parts = {p.name for p in body_parts(humanoid)}
    assert set(humanoid.shapes) <= parts and {"leg:l_thigh", "foot:r_foot"} <= parts
    assert not any(p.startswith("leg:l_hip") for p in parts), "no generated leg capsules beside the file's"
    frames = run_pass_test("A", 5, 0, "canned", params=params, keep_frames=True).frames
    r = open_renderer(scene_a, skeleton=humanoid, overlay=False)
    empty = open_renderer(dataclasses.replace(scene_a, obstacles=()), skeleton=humanoid, overlay=False)
    ours = open_renderer(dataclasses.replace(scene_a, obstacles=()), overlay=False)

    def silhouette(renderer, frame):
        renderer.show_avatar = False
        try:
            hidden = still(renderer, frame)
        finally:
            renderer.show_avatar = True
        return np.abs(still(renderer, frame).astype(int) - hidden.astype(int)).sum(axis=2) > 30

    a, b = silhouette(empty, frames[0]), silhouette(ours, canned_frames[0])
    assert a.sum() > 100 and b.sum() > 100
    assert (a & b).sum() / (a | b).sum() < 0.8, "the humanoid should look like itself, not like ctroad's avatar"
    colliding = next(f for f in frames if f.colliding)
    assert red_mask(still(r, colliding)).sum() > 20 and r.last_contacts
    assert red_mask(still(r, next(f for f in frames if not f.colliding))).sum() == 0


def test_a_skinned_character_is_drawn_as_its_skin_deformed_to_each_frame(open_renderer, scene_a):
    """The glTF character (scenes/avatars/skinned_humanoid.glb): what is drawn is its
    mesh posed by linear blend skinning at the frame, and its capsules turn red over it
    where an arm is in a post (the canned swing through scene A)."""
    from ctroad.params import Params
    from ctroad.session.world import avatar_skeleton
    from ctroad.sim.runner import run_pass_test

    params = Params(skeleton="skinned_humanoid")
    character = avatar_skeleton(params)
    frames = run_pass_test("A", 5, 0, "canned", params=params, keep_frames=True).frames
    r = open_renderer(scene_a, skeleton=character, overlay=False)
    frame = next(f for f in frames if not f.colliding and f.distance > 1.0)
    image = still(r, frame)
    world = {j: m[0] for j, m in r.kin.world(np.asarray(frame.q)[None]).items()}
    np.testing.assert_allclose(r._skin_node.mesh.primitives[0].positions, character.skin.deform(world), atol=1e-5)
    r.show_avatar = False
    try:
        hidden = still(r, frame)
    finally:
        r.show_avatar = True
    assert (np.abs(image.astype(int) - hidden.astype(int)).sum(axis=2) > 30).sum() > 100
    colliding = next(f for f in frames if f.colliding)
    assert red_mask(still(r, colliding)).sum() > 20 and r.last_contacts
    assert red_mask(image).sum() == 0


def test_a_urdf_humanoid_with_visual_geometry_is_drawn_as_that(open_renderer, scene_a, tmp_path):
    """Its visuals (a mesh head, the suit's colour) are what shows; its collision
    shapes only turn red over them where they touch something."""
    pytest.importorskip("pybullet_data")
    from ctroad.avatar.bone_map import load_bone_map
    from ctroad.params import Params
    from ctroad.session.world import avatar_skeleton
    from ctroad.sim.runner import run_pass_test
    from tests.core.test_urdf import urdf_with_visuals

    dressed = load_bone_map(urdf_with_visuals(tmp_path))
    plain = avatar_skeleton(Params(skeleton="deepmimic_humanoid"))
    frames = run_pass_test("A", 5, 0, "canned", params=Params(skeleton="deepmimic_humanoid"), keep_frames=True).frames
    frame = next(f for f in frames if not f.colliding and f.distance > 1.0)
    empty = dataclasses.replace(scene_a, obstacles=())
    a = still(open_renderer(empty, skeleton=dressed, overlay=False), frame).astype(int)
    b = still(open_renderer(empty, skeleton=plain, overlay=False), frame).astype(int)
    def green(image):        # the suit's colour, lit
        return (image[..., 1] > 110) & (image[..., 0] < 0.6 * image[..., 1]) & (image[..., 2] < 0.6 * image[..., 1])

    assert green(a).sum() > 100 and green(b).sum() == 0
    r = open_renderer(scene_a, skeleton=dressed, overlay=False)
    colliding = next(f for f in frames if f.colliding)
    still(r, colliding)
    assert r.last_contacts
    shown = {part.shape for part, meshes, _ in r._part_nodes if part.shape is not None and meshes[1].is_visible}
    assert shown and shown <= {c.shape for c in r.last_contacts} | {c.other[5:] for c in r.last_contacts}


def test_lambert_shading_draws_the_same_scene_as_the_physically_based_one(open_renderer, scene_a, canned_frames):
    """The live view's cheaper program: the same things in the same places and colours
    (it lacks only the specular light), the avatar lit from the sun's side, collisions red."""
    pbr = open_renderer(scene_a, overlay=False)
    lambert = open_renderer(scene_a, overlay=False, shading="lambert")
    for frame in (canned_frames[0], canned_frames[90]):
        a, b = still(pbr, frame), still(lambert, frame)
        assert _diff(a, b) < 2, "the two shadings should draw nearly the same picture"
        assert np.abs(a.astype(int) - b.astype(int)).max(axis=2).mean() < 3
    hidden = open_renderer(scene_a, overlay=False, shading="lambert", show_avatar=False)
    assert _diff(centre(still(lambert, canned_frames[0])), centre(still(hidden, canned_frames[0]))) > 5
    colliding = next(f for f in canned_frames if f.colliding)
    assert red_mask(still(lambert, colliding)).sum() > 20
    assert red_mask(still(lambert, canned_frames[0])).sum() == 0


def test_shading_options_are_checked(scene_a):
    with pytest.raises(ValueError, match="one of pbr, lambert"):
        Renderer(scene_a, shading="toon")
    with pytest.raises(ValueError, match="shadows need"):
        Renderer(scene_a, shading="lambert", shadows=True)


def test_the_renderer_node_offers_the_renderer_s_shadings():
    from ctroad.nodes.renderer import RendererNode
    from ctroad.render.gl import SHADINGS

    params = {p.name: p for p in RendererNode.PARAMETERS}
    for name in ("live_shading", "video_shading"):
        assert sorted(params[name].choices) == sorted(SHADINGS)


@pytest.mark.parametrize("shading", ["pbr", "lambert"])
def test_a_picture_depends_on_its_frame_alone_not_on_what_was_drawn_before(open_renderer, scene_a, canned_frames,
                                                                           shading):
    """The renderer sends GL only the uniforms whose values changed since the program
    last had them: a frame drawn after others is the frame drawn first by a new renderer."""
    colliding = next(f for f in canned_frames if f.colliding)
    sequence = [canned_frames[0], colliding, canned_frames[90], canned_frames[0]]
    r = open_renderer(scene_a, overlay=False, shading=shading)
    drawn = [still(r, f) for f in sequence]
    assert np.array_equal(drawn[0], drawn[3])
    for f, image in zip(sequence[1:3], drawn[1:3]):
        assert np.array_equal(image, still(open_renderer(scene_a, overlay=False, shading=shading), f))


def test_the_live_view_s_lean_pass_draws_what_pyrender_s_pass_draws(open_renderer, scene_a, canned_frames):
    """The Lambert renderer's forward pass sets the camera, the lights and the GL state
    once a frame instead of once a primitive: the same picture, pixel for pixel, as
    pyrender's own pass with the same program, whatever is drawn: collisions (red
    twins), see-through obstacles (blended, drawn last), another avatar, a skinned
    character's vertex colours (scene A's canned swing)."""
    from ctroad.params import Params
    from ctroad.render.lean_pass import lean_forward_pass
    from ctroad.session.world import avatar_skeleton
    from ctroad.sim.runner import run_pass_test

    def both(renderer, frame, others=None):
        pictures = []
        for lean in (True, False):
            lean_forward_pass(renderer._gl, lean)
            renderer.camera.reset()
            pictures.append(renderer.render(frame, others))
        lean_forward_pass(renderer._gl, True)
        return pictures

    r = open_renderer(scene_a, overlay=False, shading="lambert")
    colliding = next(f for f in canned_frames if f.colliding)
    see_through = 0
    for frame in [colliding] + canned_frames[::12]:
        lean, full = both(r, frame)
        assert np.array_equal(lean, full)
        # (scene A's posts come between the chase camera and the avatar at times)
        see_through += any(variants[2].is_visible or variants[3].is_visible for variants, *_ in r._obstacles.values())
    assert see_through > 0, "no frame drew a see-through obstacle: the blended path went untested"
    assert red_mask(both(r, colliding)[0]).sum() > 20
    base = load_scene(scenes_dir() / "avatars_corridor.yaml")
    world = run_avatars(base, 5, 0, keep_frames=True, max_time_s=2.5)
    two = open_renderer(base.for_avatar("a0"), others=("a1",), overlay=False, shading="lambert")
    lean, full = both(two, world.avatars["a0"].frames[-1], {"a1": world.avatars["a1"].frames[-1].q})
    assert np.array_equal(lean, full)
    params = Params(skeleton="skinned_humanoid")
    skinned = open_renderer(scene_a, skeleton=avatar_skeleton(params), overlay=False, shading="lambert")
    frame = next(f for f in run_pass_test("A", 5, 0, "canned", params=params, keep_frames=True).frames
                 if f.distance > 1.0)
    lean, full = both(skinned, frame)
    assert np.array_equal(lean, full)
