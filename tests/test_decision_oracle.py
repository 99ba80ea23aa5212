"""Oracle annotation against the distance field it reads, on a real navigable grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import Candidate, PolarAction, turn_around_candidate
from compassnav.decision.oracle import EpisodeOracle, annotate, optimal_id
from compassnav.sim.geodesic import DistanceField
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Pose


def two_rooms() -> NavigableGrid:
    """10 m x 6 m at 5 cm: a wall at x = 5 m with a door at y in [2.5, 3.5], and a sealed
    closet (x > 8.5, y > 4.5) nobody can reach."""
    cell = 0.05
    h, w = 120, 200
    free = np.ones((h, w), dtype=bool)
    free[[0, -1], :] = False
    free[:, [0, -1]] = False
    free[:, 99:101] = False
    free[50:70, 99:101] = True  # the door
    free[88:92, 170:] = False
    free[90:, 168:172] = False  # closet walls
    return NavigableGrid(free, (0.0, 0.0), cell)


def cands(pose: Pose) -> list[Candidate]:
    out = [turn_around_candidate(pose)]
    for k, (r, th) in enumerate([(1.5, 0.6), (1.7, 0.0), (1.2, -0.5)], start=1):
        a = PolarAction(r, th)
        out.append(Candidate(k, a, a.landing(pose), False))
    return out


def test_matches_field_lookup_and_turn_around_is_current_position():
    grid = two_rooms()
    goals = np.array([[8.0, 1.0], [8.2, 1.1]])
    field = DistanceField(grid, goals)
    pose = Pose(2.0, 3.0, 0.0)
    c = cands(pose)
    d = annotate(c, pose, field)
    pts = np.array([x.landing for x in c])
    np.testing.assert_allclose(d, field.lookup(pts))
    assert d[0] == pytest.approx(float(field.lookup([[2.0, 3.0]])[0]))
    # through the door: longer than the straight line
    assert d[0] > math.dist((2.0, 3.0), (8.0, 1.0))
    assert optimal_id(c, d) == 2  # straight towards the door
    oracle = EpisodeOracle(grid, goals)
    np.testing.assert_allclose(oracle.annotate(c, pose), d)


def test_unreachable_is_none():
    grid = two_rooms()
    field = DistanceField(grid, np.array([[9.5, 5.5]]))  # inside the sealed closet
    pose = Pose(2.0, 3.0, 0.0)
    d = annotate(cands(pose), pose, field)
    assert d == [None] * 4
    assert optimal_id(cands(pose), d) is None


def test_partially_unreachable_and_off_grid():
    grid = two_rooms()
    goals = np.array([[3.0, 3.0]])
    field = DistanceField(grid, goals)
    pose = Pose(2.0, 3.0, 0.0)
    c = cands(pose) + [Candidate(4, PolarAction(50.0, 0.0), (52.0, 3.0), False)]
    d = annotate(c, pose, field)
    assert d[4] is None and all(x is not None for x in d[:4])
    assert optimal_id(c, d) == int(np.argmin(d[:4]))


def test_optimal_id_ties_and_validation():
    pose = Pose(0, 0, 0)
    c = cands(pose)
    assert optimal_id(c, [1.0, 0.5, 0.5, None]) == 1
    with pytest.raises(ValueError):
        optimal_id(c, [1.0])
    assert annotate([], pose, DistanceField(two_rooms(), np.array([[1.0, 1.0]]))) == []


def test_reached_points_use_the_simulators_turn_and_step_sizes():
    """With 15-degree turns, a candidate at 40 degrees takes ceil(40/15) = 3 turns (45 deg),
    not ceil(40/30) = 2 (60 deg): predicting with the default sizes would land elsewhere."""
    from compassnav.config import load_config
    from compassnav.decision.oracle import reached_points
    from compassnav.sim.config import SimConfig
    from compassnav.sim.factory import make_simulator
    from compassnav.sim.kinematics import Kinematics
    from compassnav.sim.procedural.episode_sets import sample_episode_set

    cfg = load_config(SimConfig, None, ["camera.width=64", "camera.height=48", "agent.turn_deg=15"])
    episodes, _ = sample_episode_set("objectnav", "val", 1, seed=0, config=cfg, num_scenes=1)
    with make_simulator(cfg) as sim:
        sim.reset(episodes[0])
        pose = sim.pose
        cand = Candidate(1, PolarAction(0.5, math.radians(40)), (0.0, 0.0), False)
        by_sim = reached_points(sim, [cand], pose)[0]
        by_grid = reached_points(sim.kinematics, [cand], pose)[0]
        default_grid = reached_points(Kinematics(sim.navgrid), [cand], pose)[0]
        assert sim.pose == pose  # the agent is put back
    np.testing.assert_allclose(by_grid, by_sim, atol=1e-9)
    assert np.hypot(*(by_sim - pose.position)) > 0.2  # this start is open ahead-left
    heading = math.atan2(by_sim[1] - pose.y, by_sim[0] - pose.x)
    assert math.isclose(math.remainder(heading - pose.yaw, 2 * math.pi), math.radians(45), abs_tol=1e-6)
    assert not np.allclose(default_grid, by_sim)


def test_labels_match_the_exact_reference_on_a_real_house():
    """Candidates fanned out from random poses in a generated house, labelled for a real goal
    set: every label equals the exact shortest path through the free cells, so the optimal
    candidate is the exact one in every decision (fmm labels ran long and flipped ~1%)."""
    from compassnav.sim.procedural.house import generate_house
    from geodesic_reference import VisibilityGraph, free_region_from_grid

    house = generate_house(4, build_mesh=False)
    grid = house.navgrid
    goals = np.concatenate([o.view_points for o in house.objects if o.category == house.objects[0].category])
    oracle = EpisodeOracle(grid, goals)
    graph = VisibilityGraph(free_region_from_grid(grid))
    rng = np.random.default_rng(7)
    fp = grid.free_points()
    decisions = 0
    for x, y in fp[rng.integers(len(fp), size=20)]:
        pose = Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        c = []
        for k, th in enumerate(np.linspace(-1.0, 1.0, 5), start=1):
            a = PolarAction(float(rng.uniform(0.8, 1.7)), float(th))
            c.append(Candidate(k, a, a.landing(pose), False))
        pts = np.array([x.landing for x in c])
        inside = graph.contains(pts)
        if inside.sum() < 2:
            continue
        c = [x for x, ok in zip(c, inside, strict=True) if ok]
        d = oracle.annotate(c, pose)
        ref = [graph.distance(np.array(x.landing), goals) for x in c]
        ref = [r if math.isfinite(r) else None for r in ref]
        assert [v is None for v in d] == [r is None for r in ref]
        np.testing.assert_allclose([v for v in d if v is not None], [r for r in ref if r is not None], atol=1e-6)
        assert optimal_id(c, d) == optimal_id(c, ref)
        decisions += 1
    assert decisions >= 8
