"""The plugin's own tests: the explorer's shipped checker on the model, installed or not."""

from vdr_tca_example_plugin import MODEL

from engine.testing import check_model


def test_the_model_passes_the_checker():
    assert check_model(MODEL) == ("twin", "invariants", "deterministic", f"law: {MODEL.laws[0].name}", "oracle")


def test_with_an_acceleration_of_one_it_passes_too():
    check_model(MODEL, {"accel": 1, "p": 0.5}, laws=False)
