"""Real pybullet scenes: what the simulator holds after the scripted policy has run."""

import math

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from seepp.core.grammar import COLORS, N_SLOTS
from seepp.core.params import check_params
from seepp.core.policy import plan_actions, sample_order
from seepp.data import render as render_module
from seepp.data.render import VideoJob, render_video
from seepp.sim import geometry
from seepp.sim.camera import projection_matrix, view_matrix
from seepp.sim.episode import EpisodeFailed, board_state, run_episode
from seepp.sim.geometry import Pose2D
from seepp.sim.scene import Placement, Scene, board_footprint, footprint, sample_scene
from seepp.sim.world import World

UNSEEN = frozenset("FJQX")


def episode_for(world, word, seed, frames_per_action=3):
    rng = np.random.default_rng(seed)
    scene = sample_scene(word, COLORS, UNSEEN, rng)
    actions = plan_actions(scene.word_objects, sample_order(rng))
    return scene, actions, run_episode(world, scene, actions, frames_per_action)


def test_the_cameras_matrices_are_the_renderers_to_the_bit(world):
    """The training targets project with numpy (no pybullet loaded); the frames are rendered with
    pybullet's matrices: the two must agree exactly, or a target would sit off what the frame shows."""
    view = world.client.computeViewMatrix(geometry.CAMERA_EYE, geometry.CAMERA_TARGET, geometry.CAMERA_UP)
    projection = world.client.computeProjectionMatrixFOV(geometry.CAMERA_FOV, 1.0, geometry.CAMERA_NEAR,
                                                         geometry.CAMERA_FAR)
    assert np.array_equal(view_matrix(), np.array(view).reshape(4, 4).T)
    assert np.array_equal(projection_matrix(), np.array(projection).reshape(4, 4).T)
    assert (world.view, world.projection) == (view, projection)  # what World renders with


def test_scene_objects_are_distinct_and_do_not_overlap():
    for seed in range(20):
        scene = sample_scene("BOOK", COLORS, UNSEEN, np.random.default_rng(seed))
        objects = [p.obj for p in scene.placements]
        assert len(objects) == len(set(objects)) == 6
        assert set(scene.word_objects) <= set(objects)
        assert "".join(o.letter for o in scene.word_objects) == "BOOK"
        shapes = [footprint(p.obj, p.pose) for p in scene.placements] + [board_footprint(scene.board)]
        for i in range(len(shapes)):
            for j in range(i + 1, len(shapes)):
                assert not shapes[i].intersects(shapes[j])
        assert not UNSEEN & {o.letter for o in objects}  # BOOK has no unseen letter: neither do distractors


def test_final_simulator_state_spells_the_word(world):
    for seed, word in enumerate(["MATE", "BOOK", "JAZZ"]):
        scene, actions, episode = episode_for(world, word, seed)
        assert board_state(world, scene) == list(scene.word_objects)  # read back from pybullet's poses
        assert [f.keyframe_index for f in episode.frames if f.keyframe_index is not None] == [0, 1, 2, 3, 4]
        assert len(episode.frames) == 1 + 4 * 3
        assert [f.action_index for f in episode.frames] == [None] + [k for k in range(4) for _ in range(3)]
        assert episode.frames[0].board == [None] * N_SLOTS
        assert sum(o is not None for o in episode.frames[-1].board) == 4


def test_each_keyframe_board_matches_the_plan_so_far(world):
    scene, actions, episode = episode_for(world, "LAMP", 3)
    keyframes = [f for f in episode.frames if f.keyframe_index is not None]
    placed = set()
    for k, frame in enumerate(keyframes[1:]):
        placed.add(actions[k].obj)
        assert {o for o in frame.board if o} == placed


def test_keyframes_differ_exactly_where_a_letter_moved(world):
    scene, actions, episode = episode_for(world, "WORD", 5)
    keyframes = [f.image for f in episode.frames if f.keyframe_index is not None]
    final_poses = {i: world.letter_pose(i) for i in range(len(scene.placements))}
    index = {p.obj: i for i, p in enumerate(scene.placements)}
    for k, action in enumerate(actions):
        moved = index[action.obj]
        # where the moved letter was (its initial pose) and where it went (its final pose)
        world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
        body = world.letters[moved]  # each build makes new bodies
        before = world.segmentation() == body
        world.set_letter_pose(moved, *final_poses[moved])
        after = world.segmentation() == body
        changed = np.any(keyframes[k] != keyframes[k + 1], axis=-1)
        assert changed[before].mean() > 0.5 and changed[after].mean() > 0.5  # it left, and it arrived
        allowed = binary_dilation(before | after, iterations=1)
        assert not (changed & ~allowed).any(), f"action {k} changed pixels away from the moved letter"


def test_frames_are_deterministic(world):
    first = episode_for(world, "MATE", 11, frames_per_action=2)[2]
    again = episode_for(world, "MATE", 11, frames_per_action=2)[2]
    assert all(np.array_equal(a.image, b.image) for a, b in zip(first.frames, again.frames))


@pytest.mark.parametrize("dense", [True, False])
def test_unreachable_letter_fails_the_board_check(world, dense):
    scene = sample_scene("MATE", COLORS, UNSEEN, np.random.default_rng(0))
    far = [Placement(p.obj, Pose2D(1.4, 0.5, 0.0)) if p.obj == scene.word_objects[0] else p for p in scene.placements]
    unreachable = Scene(scene.word, scene.word_objects, tuple(far), scene.board)
    actions = plan_actions(unreachable.word_objects, (0, 1, 2, 3))
    with pytest.raises(EpisodeFailed, match="board reads"):
        run_episode(world, unreachable, actions, 2, dense=dense)


def test_keyframes_without_the_path_show_what_the_path_leads_to(world):
    """Keyframe-only episodes solve IK at the grasp and the release alone: the same boards, the
    letters within a few millimetres and degrees of where the arm's path puts them, and the
    same pictures but for a few edge pixels."""
    for seed, word in enumerate(["MATE", "JAZZ", "WORD"]):
        rng = np.random.default_rng(seed)
        scene = sample_scene(word, COLORS, UNSEEN, rng)
        actions = plan_actions(scene.word_objects, sample_order(rng))
        path = run_episode(world, scene, actions, 3)
        path_poses = [world.letter_pose(i) for i in range(len(scene.placements))]
        jump = run_episode(world, scene, actions, 3, dense=False)
        assert len(jump.frames) == 5 and [f.keyframe_index for f in jump.frames] == [0, 1, 2, 3, 4]
        keyframes = [f for f in path.frames if f.keyframe_index is not None]
        assert [f.board for f in jump.frames] == [f.board for f in keyframes]
        for i, (position, orientation) in enumerate(path_poses):
            assert math.dist(position, world.letter_pose(i)[0]) < 0.003
            turn = world.client.getEulerFromQuaternion(orientation)[2] - world.letter_yaw(i)
            assert abs((turn + math.pi) % (2 * math.pi) - math.pi) < math.radians(2)
        for a, b in zip(keyframes, jump.frames):
            differ = np.abs(a.image.astype(int) - b.image.astype(int)).max(axis=-1) > 40
            assert differ.mean() < 0.01


def test_an_episode_run_without_rendering_leaves_the_letters_where_a_rendered_one_does(world):
    """The camera only looks: skipping it (what scores a plan by pybullet's board) changes no board
    and no letter's pose, in either mode."""
    rng = np.random.default_rng(3)
    scene = sample_scene("JAZZ", COLORS, UNSEEN, rng)
    actions = plan_actions(scene.word_objects, sample_order(rng))
    for dense in (False, True):
        shown = run_episode(world, scene, actions, 2, dense=dense)
        shown_poses = [world.letter_pose(i) for i in range(len(scene.placements))]
        blind = run_episode(world, scene, actions, 2, dense=dense, render=False)
        assert [f.board for f in blind.frames] == [f.board for f in shown.frames]
        assert all(f.image is None for f in blind.frames) and shown.frames[-1].image.std() > 1
        assert [world.letter_pose(i) for i in range(len(scene.placements))] == shown_poses


def test_a_reused_world_renders_a_scene_as_a_fresh_one_does(world):
    """The world keeps its table and arm between scenes: nothing of the last scene shows in the next."""
    rng = np.random.default_rng(7)
    scene = sample_scene("QUIZ", COLORS, UNSEEN, rng)
    actions = plan_actions(scene.word_objects, sample_order(rng))
    episode_for(world, "BOOK", 1)  # another scene first, its episode run to the end
    reused = run_episode(world, scene, actions, 1, dense=False)
    fresh_world = World(64)
    try:
        fresh = run_episode(fresh_world, scene, actions, 1, dense=False)
    finally:
        fresh_world.close()
    assert all(np.array_equal(a.image, b.image) for a, b in zip(reused.frames, fresh.frames))


def test_failed_episodes_are_resampled_and_counted(world, tiny_params):
    real_sample = render_module.sample_scene
    calls = []

    def first_one_unreachable(word, colors, unseen, rng):
        scene = real_sample(word, colors, unseen, rng)
        calls.append(scene)
        if len(calls) > 1:
            return scene
        moved = tuple(Placement(p.obj, Pose2D(1.4, -0.5, math.pi)) if i == 0 else p
                      for i, p in enumerate(scene.placements))
        return Scene(scene.word, scene.word_objects, moved, scene.board)

    data, render = check_params(tiny_params).data, check_params(tiny_params).render
    episode, rejected = render_video(world, VideoJob(0, "MATE"), data, render, sample=first_one_unreachable)
    assert rejected == 1 and len(calls) == 2
    assert episode.frames[-1].board == list(calls[1].word_objects)


def test_board_letters_are_at_least_8_pixels_at_64(world):
    scene, actions, episode = episode_for(world, "MWIO", 2, frames_per_action=1)
    seg = world.segmentation()  # world is 64x64, final state: all four on the board
    for obj in scene.word_objects:
        body = world.letters[[p.obj for p in scene.placements].index(obj)]
        rows, cols = np.nonzero(seg == body)
        assert rows.max() - rows.min() + 1 >= 8, f"{obj.text} spans {rows.max() - rows.min() + 1} px"


def test_board_reads_left_to_right_in_the_image(world):
    scene, actions, episode = episode_for(world, "ABCD", 4, frames_per_action=1)
    seg = world.segmentation()
    columns = []
    for obj in scene.word_objects:
        body = world.letters[[p.obj for p in scene.placements].index(obj)]
        columns.append(np.nonzero(seg == body)[1].mean())
    assert columns == sorted(columns)


def test_every_letter_in_view(world):
    for seed in range(5):
        scene = sample_scene("QUIZ", COLORS, UNSEEN, np.random.default_rng(seed))
        world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
        seg = world.segmentation()
        for body in world.letters:
            rows, cols = np.nonzero(seg == body)
            assert len(rows) > 10
            assert rows.min() > 0 and cols.min() > 0 and rows.max() < 63 and cols.max() < 63


