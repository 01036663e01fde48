"""problem_from_model: the one builder of named instances agrees with its steps done by hand."""

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.instances import problem_from_model
from milpgrasp.sweeps import build_problem


def test_a_bundled_model_is_load_sample_and_table():
    obj = mg.load_object("shark")
    contacts = mg.sample_contacts(obj, 40, scheme="surface", rng=3)
    by_hand = mg.SelectionProblem.from_contacts(
        contacts, 6, metric="q1", friction=mg.PyramidFriction(0.3, 5), gravity=1.5, resolution=2
    )
    problem = problem_from_model(
        "shark", k=6, n_candidates=40, metric="q1", friction="pyramid", mu=0.3, edges=5, gravity=1.5, resolution=2,
        scheme="surface", seed=3,
    )
    np.testing.assert_array_equal(problem.support, by_hand.support)
    np.testing.assert_array_equal(problem.offset, by_hand.offset)
    np.testing.assert_array_equal(problem.geometry.contacts.points, contacts.points)
    assert (problem.k, problem.metric) == (6, "q1")


def test_an_object_already_loaded_gives_the_table_of_its_name():
    by_name = problem_from_model("vase", k=4, n_candidates=20, friction="coulomb", mu=0.4, resolution=2, seed=1)
    by_object = problem_from_model(mg.load_object("vase"), k=4, n_candidates=20, friction=mg.Coulomb(0.4),
                                   resolution=2, seed=1)
    np.testing.assert_array_equal(by_name.support, by_object.support)


def test_explicit_directions_replace_the_grid():
    directions = mg.random_directions(50, 6, rng=0)
    problem = problem_from_model("brain", k=3, n_candidates=10, directions=directions)
    assert problem.support.shape == (50, 10)


def test_the_random_table_is_the_sweeps_instance():
    problem = problem_from_model("random-table", k=4, n_candidates=14, resolution=2, gravity=0.5, seed=2)
    swept = build_problem("random-table", k=4, seed=2, gravity=0.5, candidates=14, resolution=2)
    np.testing.assert_array_equal(problem.support, swept.support)
    np.testing.assert_array_equal(problem.offset, swept.offset)
    assert problem.geometry is None and np.all(problem.support >= 0)


def test_the_package_face_lists_it_and_the_sweeps():
    assert mg.problem_from_model is problem_from_model
    assert mg.sweeps.build_problem is build_problem
    assert "problem_from_model" in dir(mg) and "bench" not in dir(mg)


@pytest.mark.parametrize(
    "model, options, error, match",
    [
        ("random-table", {"friction": "coulomb"}, ValueError, "`friction`: the synthetic model 'random-table' is frictionless"),
        ("random-table", {"gravity": [0.0, 0.0, -1.0]}, ValueError, "`gravity`: the synthetic model .* takes a magnitude"),
        ("random-table", {"gravity": -1.0}, ValueError, "`gravity` must be >= 0"),
        ("random-table", {"directions": np.eye(6)}, ValueError, "`directions`: the synthetic model"),
        # the mesh's refusal before anything is drawn (it was numpy's MemoryError, or a dimension error)
        ("random-table", {"resolution": 12, "n_candidates": 100}, ValueError, r"needs about 5\.06 GB .*`max_table_bytes`"),
        ("random-table", {"resolution": 10**4}, ValueError, "`max_table_bytes`"),
        ("random-table", {"n_candidates": 10**8, "resolution": 3}, ValueError, "`max_table_bytes`"),
        ("brain", {"friction": "glue"}, ValueError, "`friction` must be one of 'frictionless'"),
        ("brain", {"friction": 0.5}, TypeError, "`friction` must be a friction model name"),
        ("brain", {"seed": -1}, ValueError, "`seed` must be >= 0"),
        ("brain", {"k": 0}, ValueError, "`k` must be >= 1"),
        ("brain", {"k": 11}, ValueError, r"`k` must be <= the number of candidate contacts \(10\)"),
        (3, {}, TypeError, "`model` must be a bundled model name, a mesh path"),
        ("nosuchmodel", {}, FileNotFoundError, "not a bundled model name"),
    ],
)
def test_bad_settings_are_named(model, options, error, match):
    settings = {"k": 3, "n_candidates": 10, "resolution": 2, **options}
    with pytest.raises(error, match=match):
        problem_from_model(model, **settings)
