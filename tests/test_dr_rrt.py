"""The DR-RRT example (examples/dr_rrt): Dubins geometry, the planner's guarantees checked by Monte Carlo of
the original nonlinear car, and the Cantelli-sum rule against the fixed-allocation rule."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from treeringc import load_spec

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "dr_rrt"
sys.path.insert(0, str(EXAMPLE))

import dubins  # noqa: E402
from car_model import load_car  # noqa: E402
from planner import (CantelliRule, FixedAllocationRule, obstacle_risks, path_risk_cantelli, plan,  # noqa: E402
                     start_moments, steer)
from scene import DISC_SCENE, SCENE  # noqa: E402

EPSILON = 0.1
SAMPLES = 10_000
WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")  # Dubins (1957): the shortest path is one of these


@pytest.fixture(scope="module")
def car(tmp_path_factory):
    return load_car(generated_dir=tmp_path_factory.mktemp("dr_rrt_generated"))


@pytest.fixture(scope="module")
def planned(car):
    return plan(car, SCENE, CantelliRule(EPSILON), iterations=300, seed=0, stop_at_goal=True)


# --- the original car, simulated without any moment code -------------------------------------------------
def car_parameters():
    spec = load_spec(str(EXAMPLE / "car.yaml"))
    constants = {name: float(value) for name, value in spec.constants}
    laws = dict(spec.disturbances)
    for law in laws.values():
        assert law.family == "normal"
    return constants, {name: (float(law["mean"]), math.sqrt(float(law["var"]))) for name, law in laws.items()}


def simulate(start, inputs, samples, seed, start_cov=None):
    """Positions (steps + 1, samples, 2) of x += dt v cos(theta), y += dt v sin(theta), v += w_v,
    theta += u + w_theta from the start pose (numpy's multivariate normal samples about it when start_cov is
    given) at the nominal speed."""
    constants, noise = car_parameters()
    rng = np.random.default_rng(seed)
    if start_cov is None:
        x, y, theta = (np.full(samples, float(c)) for c in start)
    else:
        x, y, theta = rng.multivariate_normal(np.asarray(start, dtype=float), np.asarray(start_cov), samples).T
    v = np.full(samples, constants["speed"])
    out = [np.stack([x, y], axis=-1)]
    for u in inputs:
        x, y = x + constants["dt"] * v * np.cos(theta), y + constants["dt"] * v * np.sin(theta)
        v = v + rng.normal(*noise["w_v"], samples)
        theta = theta + u + rng.normal(*noise["w_theta"], samples)
        out.append(np.stack([x, y], axis=-1))
    return np.array(out)


def inside_convex(vertices, points):
    """Points on the inner side of every edge of a counter-clockwise polygon (cross products)."""
    inside = np.ones(points.shape[:-1], dtype=bool)
    for k in range(len(vertices)):
        (x0, y0), (x1, y1) = vertices[k], vertices[(k + 1) % len(vertices)]
        inside &= (x1 - x0) * (points[..., 1] - y0) - (y1 - y0) * (points[..., 0] - x0) >= 0
    return inside


# --- the planner ------------------------------------------------------------------------------------------
def test_path_reaches_goal_region(car, planned):
    assert planned.goal_node is not None
    inputs = planned.path_inputs()
    assert np.all(np.abs(inputs) <= car.max_turn + 1e-12)
    positions = simulate(SCENE.start, inputs, SAMPLES, seed=1)
    end_mean = positions[-1].mean(axis=0)
    assert np.linalg.norm(end_mean - np.array(SCENE.goal)) <= SCENE.goal_radius


def test_every_node_bound_is_below_epsilon_and_is_the_whole_path_bound(car, planned):
    assert len(planned.nodes) > 10
    for index, node in enumerate(planned.nodes):
        assert 0.0 <= node.bound < EPSILON
        # The bound added up edge by edge equals the Cantelli sum of the path propagated in one go.
        if index:
            assert path_risk_cantelli(car, SCENE, planned, index) == pytest.approx(node.bound, rel=1e-9, abs=1e-15)


def test_monte_carlo_collision_frequency_is_below_the_claimed_bound(car, planned):
    inputs = planned.path_inputs()
    claimed = planned.nodes[planned.goal_node].bound
    positions = simulate(SCENE.start, inputs, SAMPLES, seed=2)[1:]
    hit = np.zeros(SAMPLES, dtype=bool)
    for obstacle in SCENE.obstacles:
        hit |= inside_convex(obstacle.vertices, positions).any(axis=0)
    assert hit.mean() <= claimed


def test_moments_along_the_path_match_monte_carlo(car, planned):
    """The bound is only as good as the moments: z-scores of the mean and of directional variances."""
    inputs = planned.path_inputs()
    start = SCENE.start
    m = car.moments.propagate(car.moments.initial_moments(x=start[0], y=start[1], theta=start[2]),
                              inputs=inputs[:, None])
    positions = simulate(start, inputs, SAMPLES, seed=3)
    for t in (len(inputs) // 2, len(inputs)):
        mu, sigma, sample = car.moments.mean(m[t]), car.moments.covariance(m[t]), positions[t]
        for direction in ([1, 0], [0, 1], [1, 1], [1, -1]):
            a = np.array(direction, dtype=float) / np.linalg.norm(direction)
            g = sample @ a
            variance = a @ sigma @ a
            assert abs(g.mean() - a @ mu) / math.sqrt(variance / SAMPLES) < 5
            centred = g - a @ mu
            spread = math.sqrt(np.var(centred**2) / SAMPLES)
            assert abs(np.mean(centred**2) - variance) / spread < 5


def test_halfspace_risk_bounds_monte_carlo_where_it_is_tight(car, planned):
    """Half-planes 0.5 to 2 standard deviations from the end of the path: frequency <= Cantelli bound."""
    inputs = planned.path_inputs()
    start = SCENE.start
    m_end = car.moments.propagate(car.moments.initial_moments(x=start[0], y=start[1], theta=start[2]),
                                  inputs=inputs[:, None])[-1]
    end = simulate(start, inputs, SAMPLES, seed=4)[-1]
    mu, sigma = car.moments.mean(m_end), car.moments.covariance(m_end)
    for angle in np.linspace(0, 2 * math.pi, 8, endpoint=False):
        a = np.array([math.cos(angle), math.sin(angle)])
        for k in (0.5, 1.0, 2.0):
            b = -(a @ mu) - k * math.sqrt(a @ sigma @ a)     # E[a.p + b] = -k sd; violated when a.p + b > 0
            bound = float(car.moments.halfspace_risk(m_end, a, b))
            assert bound == pytest.approx(1 / (1 + k * k))
            frequency = np.mean(end @ a + b > 0)
            assert frequency <= bound + 3 * math.sqrt(bound * (1 - bound) / SAMPLES)


def fixed_condition_by_loops(car, moments, epsilon_step):
    """The prior rule's sufficient condition, written out step by step: (K, B) booleans."""
    steps, batch = moments.shape[:2]
    out = np.zeros((steps, batch), dtype=bool)
    factor = math.sqrt((1 - epsilon_step) / epsilon_step)
    for t in range(steps):
        for e in range(batch):
            mu, sigma = car.moments.mean(moments[t, e]), car.moments.covariance(moments[t, e])
            out[t, e] = all(
                any(a @ mu + b >= math.sqrt(a @ sigma @ a) * factor for a, b in zip(o.a, o.b))
                for o in SCENE.obstacles)
    return out


def test_cantelli_sum_is_never_above_the_fixed_allocation(car, planned):
    horizon = 50
    fixed = FixedAllocationRule(EPSILON, horizon, len(SCENE.obstacles))
    new = CantelliRule(EPSILON)
    rng = np.random.default_rng(5)
    both, only_new, checked = 0, 0, 0
    for _ in range(40):
        parents = rng.choice(len(planned.nodes), size=5)
        target = (*rng.uniform(0, 10, 2), rng.uniform(-math.pi, math.pi))
        edges = steer(car, np.stack([planned.nodes[i].moments for i in parents]),
                      np.stack([planned.nodes[i].pose for i in parents]), target, max_steps=8)
        after = edges.moments[1:]
        passes = fixed.step_passes(car, after, SCENE.obstacles)
        assert np.array_equal(passes, fixed_condition_by_loops(car, after, fixed.per_step))
        # Step by step: wherever the condition holds, every obstacle's Cantelli bound is within its share.
        per_obstacle = obstacle_risks(car, after, SCENE.obstacles)
        assert np.all(per_obstacle[passes] <= fixed.per_step * (1 + 1e-12))
        allocated = fixed.edge_bounds(car, after, edges.active, SCENE.obstacles)
        cantelli = new.edge_bounds(car, after, edges.active, SCENE.obstacles)
        accepted = np.isfinite(allocated)
        assert np.all(cantelli[accepted] <= allocated[accepted] * (1 + 1e-12))
        assert np.all(allocated[accepted] <= EPSILON)
        both += int(accepted.sum())
        only_new += int((~accepted & (cantelli < EPSILON)).sum())
        checked += len(parents)
    # Not vacuous: the fixed rule accepts some edges, and the new rule accepts strictly more.
    assert checked == 200 and both >= 5 and only_new >= 5


def test_every_node_the_fixed_rule_accepts_the_new_rule_accepts_too(car):
    """Planner level: along each path of the fixed-allocation tree the Cantelli sum is within the allocation."""
    fixed = FixedAllocationRule(EPSILON, 50, len(SCENE.obstacles))
    tree = plan(car, SCENE, fixed, iterations=150, seed=0, horizon=50)
    assert len(tree.nodes) > 5
    for index, node in enumerate(tree.nodes[1:], start=1):
        assert node.bound == pytest.approx(node.steps * len(SCENE.obstacles) * fixed.per_step)
        assert path_risk_cantelli(car, SCENE, tree, index) <= node.bound <= EPSILON


# --- Dubins geometry --------------------------------------------------------------------------------------
def endpoint_by_integration(path, points=401):
    """Integrate the path's heading numerically (Simpson, per segment) to its end: independent of the arc
    formulas, so it checks both the segment lengths and `heading_at` (which the steering turns into inputs)."""
    x, y = path.start[0], path.start[1]
    weights = np.ones(points)
    weights[1:-1:2], weights[2:-1:2] = 4, 2
    begin = 0.0
    for length in path.segments:
        s = np.linspace(begin, begin + length, points)
        heading = path.heading_at(s)
        h = (s[1] - s[0]) / 3
        x, y = x + h * weights @ np.cos(heading), y + h * weights @ np.sin(heading)
        begin += length
    return x, y, float(path.heading_at(path.length))


def random_pose_pairs(count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (tuple(rng.uniform(-4, 4, 2)) + (rng.uniform(-math.pi, math.pi),),
               tuple(rng.uniform(-4, 4, 2)) + (rng.uniform(-math.pi, math.pi),), rng.uniform(0.5, 2.5))


def angle_gap(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def test_every_dubins_word_reaches_the_goal_pose():
    words = set()
    for start, goal, radius in random_pose_pairs(60, seed=6):
        for path in dubins.all_paths(start, goal, radius):
            words.add(path.word)
            assert min(path.segments) >= 0
            x, y, heading = endpoint_by_integration(path)
            assert math.hypot(x - goal[0], y - goal[1]) < 1e-6
            assert angle_gap(heading, goal[2]) < 1e-9
            assert np.allclose(path.pose_at(path.length)[:2], goal[:2], atol=1e-9)
    assert words == set(WORDS)


def segment_end(start, word, lengths, radius):
    """End pose of three segments, from the centre-of-circle construction (test's own geometry)."""
    x, y, heading = start
    for letter, d in zip(word, lengths):
        if letter == "S":
            x, y = x + d * math.cos(heading), y + d * math.sin(heading)
            continue
        side = 1 if letter == "L" else -1
        cx, cy = x - side * radius * math.sin(heading), y + side * radius * math.cos(heading)
        heading += side * d / radius
        x, y = cx + side * radius * math.sin(heading), cy - side * radius * math.cos(heading)
    return x, y, heading


def numerical_shortest_length(start, goal, radius, rng, restarts=10):
    """Shortest path over the six words found by solving the end-pose equations (x, y, heading) for the three
    segment lengths from random starting guesses."""
    from scipy.optimize import root

    best = math.inf
    for word in WORDS:
        def residual(z):
            x, y, heading = segment_end(start, word, radius * z, radius)
            return [x - goal[0], y - goal[1], math.remainder(heading - goal[2], 2 * math.pi)]

        for _ in range(restarts):
            z0 = rng.uniform(0, 2 * math.pi, 3)
            if word[1] == "S":
                z0[1] = rng.uniform(0, 10 / radius)
            fit = root(residual, z0, method="hybr", options={"xtol": 1e-13})
            if np.max(np.abs(residual(fit.x))) > 1e-9 or (word[1] == "S" and fit.x[1] < 0):
                continue
            # An arc of angle t ends where the arc of t mod 2 pi does (also for t < 0, driving on around).
            turns = [t % (2 * math.pi) if letter != "S" else t for t, letter in zip(fit.x, word)]
            best = min(best, radius * sum(turns))
    return best


def test_dubins_shortest_length_matches_a_numerical_search():
    rng = np.random.default_rng(7)
    for start, goal, radius in random_pose_pairs(30, seed=8):
        exact = dubins.shortest_path(start, goal, radius).length
        searched = numerical_shortest_length(start, goal, radius, rng)
        assert exact == pytest.approx(searched, abs=1e-6)


def test_plan_command_prints_the_comparison(tmp_path, capsys):
    import plan as plan_script

    argv = ["--epsilon", "0.1", "--seed", "0", "--iterations", "60", "--generated-dir", str(tmp_path)]
    assert plan_script.main(argv) == 0
    out = capsys.readouterr().out
    assert "nodes explored" in out and "Cantelli sum (new)" in out and "fixed allocation (prior)" in out


def test_plan_command_draws_the_tree(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    import plan as plan_script

    plot = tmp_path / "tree.png"
    argv = ["--iterations", "30", "--no-compare", "--plot", str(plot), "--generated-dir", str(tmp_path)]
    assert plan_script.main(argv) == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- round obstacles through the spec's polynomial constraint ---------------------------------------------
@pytest.fixture(scope="module")
def disc_car(tmp_path_factory):
    return load_car(EXAMPLE / "car_discs.yaml", generated_dir=tmp_path_factory.mktemp("dr_rrt_discs"))


@pytest.fixture(scope="module")
def disc_planned(disc_car):
    return plan(disc_car, DISC_SCENE, CantelliRule(EPSILON), iterations=300, seed=0, stop_at_goal=True)


def test_disc_scene_path_reaches_the_goal_below_epsilon(disc_car, disc_planned):
    assert disc_planned.goal_node is not None
    claimed = disc_planned.nodes[disc_planned.goal_node].bound
    assert 0 < claimed < EPSILON
    assert path_risk_cantelli(disc_car, DISC_SCENE, disc_planned) == pytest.approx(claimed, rel=1e-9)


def test_disc_scene_monte_carlo_collision_frequency_is_below_the_bound(disc_car, disc_planned):
    """The un-lifted car simulated along the planned inputs: collisions with the discs (any step) happen less
    often than the summed Cantelli bounds of the disc constraint claim, and so does each step and disc."""
    inputs = disc_planned.path_inputs()
    claimed = disc_planned.nodes[disc_planned.goal_node].bound
    positions = simulate(DISC_SCENE.start, inputs, 40_000, seed=3)[1:]
    hit = np.zeros(positions.shape[1], dtype=bool)
    start = np.asarray(DISC_SCENE.start)
    moments = disc_car.moments.propagate(disc_car.moments.initial_moments(x=start[0], y=start[1], theta=start[2]),
                                         inputs=inputs[:, None])[1:]
    for disc in DISC_SCENE.obstacles:
        inside = disc.contains(positions)
        hit |= inside.any(axis=0)
        frequency = inside.mean(axis=1)
        bound = disc.risk(disc_car, moments)
        assert np.all(bound >= frequency - 5.5 * np.sqrt(np.maximum(frequency, 1 / 40_000) / 40_000))
    assert hit.mean() <= claimed


# --- a start from an estimator's mean and covariance --------------------------------------------------
# position uncertain by 1 cm, heading by 0.001 rad, the heading correlated with the cross-track position
# (larger spreads leave no path through the gap within the chance constraint)
START_COV = ((0.01**2, 2e-5, 0.0), (2e-5, 0.01**2, 5e-6), (0.0, 5e-6, 0.001**2))


@pytest.fixture(scope="module")
def uncertain(car):
    import dataclasses
    scene = dataclasses.replace(SCENE, start_cov=START_COV)
    return scene, plan(car, scene, CantelliRule(EPSILON), iterations=300, seed=2, stop_at_goal=True)


def test_an_uncertain_start_is_planned_from_its_mean_and_covariance(car, uncertain):
    scene, tree = uncertain
    root = tree.nodes[0].moments
    np.testing.assert_allclose(car.moments.mean(root), SCENE.start[:2], atol=1e-15)
    np.testing.assert_allclose(car.moments.covariance(root), np.asarray(START_COV)[:2, :2], atol=1e-15)
    assert np.array_equal(root, start_moments(car, scene))
    assert tree.goal_node is not None
    claimed = tree.nodes[tree.goal_node].bound
    assert claimed < EPSILON
    assert path_risk_cantelli(car, scene, tree) == pytest.approx(claimed, rel=1e-9)
    # the start's spread costs risk: the same inputs from the known start claim less
    known = car.moments.propagate(start_moments(car, SCENE), inputs=tree.path_inputs()[:, None])
    assert obstacle_risks(car, known[1:], SCENE.obstacles).sum() < claimed


def test_uncertain_start_collisions_and_moments_against_monte_carlo(car, uncertain):
    scene, tree = uncertain
    inputs = tree.path_inputs()
    positions = simulate(SCENE.start, inputs, SAMPLES, seed=4, start_cov=START_COV)
    hit = np.zeros(SAMPLES, dtype=bool)
    for obstacle in SCENE.obstacles:
        hit |= inside_convex(obstacle.vertices, positions[1:]).any(axis=0)
    assert hit.mean() <= tree.nodes[tree.goal_node].bound
    m = car.moments.propagate(start_moments(car, scene), inputs=inputs[:, None])
    for t in (0, len(inputs) // 2, len(inputs)):
        mu, sigma, sample = car.moments.mean(m[t]), car.moments.covariance(m[t]), positions[t]
        for direction in ([1, 0], [0, 1], [1, 1], [1, -1]):
            a = np.array(direction, dtype=float) / np.linalg.norm(direction)
            g = sample @ a
            variance = a @ sigma @ a
            assert abs(g.mean() - a @ mu) / math.sqrt(variance / SAMPLES) < 5
            centred = g - a @ mu
            assert abs(np.mean(centred**2) - variance) / math.sqrt(np.var(centred**2) / SAMPLES) < 5


def test_plan_command_takes_a_start_covariance(tmp_path, capsys):
    import plan as plan_script
    flat = [str(v) for row in START_COV for v in row]
    argv = ["--iterations", "60", "--no-compare", "--start-cov", *flat, "--generated-dir", str(tmp_path)]
    assert plan_script.main(argv) == 0
    assert "DR-RRT" in capsys.readouterr().out


# --- the order-4 bound (plan.py --risk best) --------------------------------------------------------------
def test_risk_method_reaches_the_generated_bound(disc_car, disc_planned):
    """The rule's method reaches the generated `risk`: a disc car compiled without `order: 4` refuses `best`
    (naming the key), and a polygon asks for the order-4 `face` constraint its car lacks."""
    inputs = disc_planned.path_inputs()
    moments = disc_car.moments.propagate(start_moments(disc_car, DISC_SCENE), inputs=inputs[:, None])[1:]
    with pytest.raises(ValueError, match="`order: 4`"):
        obstacle_risks(disc_car, moments, DISC_SCENE.obstacles, "best")
    assert CantelliRule(EPSILON, method="best").name != CantelliRule(EPSILON).name
    with pytest.raises(ValueError, match="'face' constraint"):
        SCENE.obstacles[0].risk(disc_car, moments, "best")


@pytest.fixture(scope="module")
def faces_car(tmp_path_factory):
    """car_faces4.yaml: the walls scene's car with a half-plane constraint of order 4 (181 central moments)."""
    return load_car(EXAMPLE / "car_faces4.yaml", generated_dir=tmp_path_factory.mktemp("dr_rrt_faces"),
                    max_seconds=600)


@pytest.mark.slow
def test_order_four_half_planes_are_cantelli_there_and_bound_the_frequency(faces_car, car, planned):
    """Along the planned path: the order-4 car's Cantelli equals the order-2 car's (the same E[g], Var[g] of each
    face), `best` is never above it, and each obstacle's `best` bound is >= the simulated frequency."""
    inputs = planned.path_inputs()
    order2 = car.moments.propagate(start_moments(car, SCENE), inputs=inputs[:, None])[1:]
    order4 = faces_car.moments.propagate(start_moments(faces_car, SCENE), inputs=inputs[:, None])[1:]
    cantelli = obstacle_risks(faces_car, order4, SCENE.obstacles)
    best = obstacle_risks(faces_car, order4, SCENE.obstacles, "best")
    np.testing.assert_allclose(cantelli, obstacle_risks(car, order2, SCENE.obstacles), rtol=1e-9, atol=1e-15)
    assert np.all(best <= cantelli * (1 + 1e-12))
    positions = simulate(SCENE.start, inputs, SAMPLES, seed=6)[1:]
    for k, obstacle in enumerate(SCENE.obstacles):
        frequency = obstacle.contains(positions).mean(axis=1)
        assert np.all(best[:, k] >= frequency - 5.5 * np.sqrt(np.maximum(frequency, 1 / SAMPLES) / SAMPLES))


@pytest.mark.slow
def test_order_four_bound_keeps_more_nodes_and_no_longer_path(faces_car):
    """On the same samples at epsilon 0.1, `best` keeps at least as many nodes as Cantelli and reaches the goal
    with a path no longer; its path's bound is below epsilon and above the collision frequency of the car
    simulated by treeringc's own simulator of the spec (no moments)."""
    import plan as plan_script

    cantelli, best = (plan(faces_car, SCENE, CantelliRule(EPSILON, method=m), iterations=200, seed=0)
                      for m in ("cantelli", "best"))
    assert len(best.nodes) >= len(cantelli.nodes)
    assert best.goal_node is not None
    if cantelli.goal_node is not None:
        assert best.path_length(faces_car) <= cantelli.path_length(faces_car)
    bound = path_risk_cantelli(faces_car, SCENE, best, method="best")
    assert bound == pytest.approx(best.nodes[best.goal_node].bound, rel=1e-9, abs=1e-15)
    assert bound < EPSILON
    frequency = plan_script.collision_frequency(EXAMPLE / "car_faces4.yaml", SCENE, best.path_inputs(), SAMPLES,
                                                seed=5)
    assert frequency <= bound + 5.0 * np.sqrt(max(bound, 1 / SAMPLES) / SAMPLES)


# --- round obstacles at order 4: the tangent half-plane (car_tangent4.yaml) ----------------------------------
@pytest.fixture(scope="module")
def tangent_car(tmp_path_factory):
    """car_tangent4.yaml: the disc car with each disc's tangent half-plane as a constraint of order 4 (181
    central moments, about 20 s to compile)."""
    return load_car(EXAMPLE / "car_tangent4.yaml", generated_dir=tmp_path_factory.mktemp("dr_rrt_tangent"),
                    max_seconds=600)


# A start spread of 10 cm and 0.02 rad, driven east past the disc in front of the goal (centre (6.6, 5),
# radius 0.8): from y = 5.95 the mean passes 1 to 2 sigma from the disc, where P(in the disc) is percents; from
# y = 5 it drives into the disc.
SPREAD_COV = ((0.1**2, 0.0, 0.0), (0.0, 0.1**2, 0.0), (0.0, 0.0, 0.02**2))
PAST_AND_INTO_DISC = (((1.0, 5.95, 0.0), np.zeros(16)), ((1.0, 5.0, 0.0), np.zeros(14)))


@pytest.mark.slow
def test_tangent_bound_is_above_the_monte_carlo_frequency_in_the_disc(tangent_car, disc_car):
    """At every step of a car driven past and into a disc (numpy simulation of the un-lifted car, 2e4
    samples): the tangent half-plane's `best`, and its minimum with the disc's Cantelli (the rule), are >= the
    frequency of being inside the disc minus 4 sigma. Not vacuous: frequencies of percents, where the rule is
    below Cantelli, and the tangent alone is above Cantelli at the closest approach (so the rule takes the
    minimum). The disc's Cantelli on this car equals car_discs.yaml's (the same E[g], Var[g]); a mean inside
    the disc makes the tangent bound 1 and leaves the disc's Cantelli."""
    import dataclasses
    disc = DISC_SCENE.obstacles[2]
    samples = 20_000
    informative, tighter, looser = 0, 0, 0
    for seed, (start, inputs) in enumerate(PAST_AND_INTO_DISC, start=8):
        scene = dataclasses.replace(DISC_SCENE, start=start, start_cov=SPREAD_COV)
        moments = tangent_car.moments.propagate(start_moments(tangent_car, scene), inputs=inputs[:, None])[1:]
        order2 = disc_car.moments.propagate(start_moments(disc_car, scene), inputs=inputs[:, None])[1:]
        cantelli = disc.risk(tangent_car, moments)
        np.testing.assert_allclose(cantelli, disc.risk(disc_car, order2), rtol=1e-9, atol=1e-15)
        half_plane = disc.half_plane_risk(tangent_car, moments)
        rule = disc.risk(tangent_car, moments, "best")
        np.testing.assert_array_equal(rule, np.minimum(half_plane, cantelli))
        frequency = disc.contains(simulate(start, inputs, samples, seed=seed, start_cov=SPREAD_COV)[1:]).mean(1)
        noise = 4 * np.sqrt(np.maximum(frequency, 1 / samples) / samples)
        assert np.all(half_plane >= frequency - noise) and np.all(rule >= frequency - noise)
        outside = np.linalg.norm(tangent_car.moments.mean(moments) - np.asarray(disc.centre), axis=-1) > disc.radius
        assert np.all(half_plane[~outside] == 1.0) and np.all(rule[~outside] == cantelli[~outside])
        seen = outside & (frequency > 0.005)
        informative += int(seen.sum())
        tighter += int(np.sum(rule[seen] < 0.9 * cantelli[seen]))
        looser += int(np.sum(half_plane[seen] > cantelli[seen]))
    assert (~outside).sum() >= 2, "the second drive should end inside the disc"
    assert informative >= 3 and tighter >= 2 and looser >= 1, (informative, tighter, looser)


@pytest.mark.slow
def test_every_edge_cantelli_accepts_the_order_four_rule_accepts_and_more(tangent_car):
    """200 candidate edges from a Cantelli tree of the tangent car: the order-4 rule's edge bound is never above
    Cantelli's, so it accepts every edge Cantelli does at epsilon 0.1, and some Cantelli rejects."""
    tree = plan(tangent_car, DISC_SCENE, CantelliRule(EPSILON), iterations=60, seed=0)
    cantelli_rule, best_rule = CantelliRule(EPSILON), CantelliRule(EPSILON, method="best")
    rng = np.random.default_rng(9)
    both, only_best = 0, 0
    for _ in range(40):
        parents = rng.choice(len(tree.nodes), size=5)
        target = (*rng.uniform(0, 10, 2), rng.uniform(-math.pi, math.pi))
        edges = steer(tangent_car, np.stack([tree.nodes[i].moments for i in parents]),
                      np.stack([tree.nodes[i].pose for i in parents]), target, max_steps=8)
        parent = np.array([tree.nodes[i].bound for i in parents])
        cantelli, best = (parent + rule.edge_bounds(tangent_car, edges.moments[1:], edges.active, DISC_SCENE.obstacles)
                          for rule in (cantelli_rule, best_rule))
        assert np.all(best <= cantelli)
        both += int((cantelli < EPSILON).sum())
        only_best += int(((best < EPSILON) & (cantelli >= EPSILON)).sum())
    assert both >= 20 and only_best >= 5, (both, only_best)   # measured: see examples/dr_rrt/README.md


@pytest.mark.slow
def test_order_four_disc_rule_keeps_more_nodes_and_its_plan_is_checked_by_monte_carlo(tangent_car):
    """120 samples (seed 0) at epsilon 0.1 on the disc scene: the order-4 rule keeps more nodes than Cantelli
    (84 against 76 when measured) and reaches the goal; its path's bound, recomputed from the root, is its
    goal node's, below epsilon and above the collision frequency of treeringc's own simulation of the spec.
    Its path is not asserted no longer: it is 9.2 m against Cantelli's 8.8 m (examples/dr_rrt/README.md)."""
    import plan as plan_script

    cantelli, best = (plan(tangent_car, DISC_SCENE, CantelliRule(EPSILON, method=m), iterations=120, seed=0)
                      for m in ("cantelli", "best"))
    assert len(best.nodes) > len(cantelli.nodes)
    assert best.rejected_for_risk < cantelli.rejected_for_risk
    assert best.goal_node is not None
    bound = path_risk_cantelli(tangent_car, DISC_SCENE, best, method="best")
    assert bound == pytest.approx(best.nodes[best.goal_node].bound, rel=1e-9, abs=1e-15)
    assert bound < EPSILON
    frequency = plan_script.collision_frequency(EXAMPLE / "car_tangent4.yaml", DISC_SCENE, best.path_inputs(),
                                                SAMPLES, seed=5)
    assert frequency <= bound + 5.0 * np.sqrt(max(bound, 1 / SAMPLES) / SAMPLES)
