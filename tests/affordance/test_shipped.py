"""The shipped stage-1 model (checkpoints/affordance): the text decides the map. In one crop of
the demo bedroom, "lie down on the bed" puts the highest pelvis value on the bed and "sit on the
chair" on the chair, and the two maps differ where those objects are."""

from __future__ import annotations

import numpy as np
import pytest

from msq_hsi.paths import checkpoint_path

SHIPPED = checkpoint_path("checkpoints/affordance")
pytestmark = pytest.mark.skipif(not (SHIPPED / "config.json").is_file(),
                                reason="no shipped stage-1 model in checkpoints/affordance")


@pytest.fixture(scope="module")
def bedroom():
    from affordance.predictor import AffordancePredictor
    from scenes.crop import crop_scene
    from scenes.demo import demo_scene

    scene = demo_scene("bedroom")
    points, _ = crop_scene(scene, centre_xy=np.array([0.0, 0.0]), size=4.0, num_points=8192,
                           seed=0)
    ids = {i.label: i.id for i in scene.instances}
    return AffordancePredictor.from_pretrained(SHIPPED), points, ids


def test_sit_on_the_chair_and_lie_on_the_bed_give_different_maps(bedroom):
    model, points, ids = bedroom
    lie = model.predict(points, "lie down on the bed")
    sit = model.predict(points, "sit on the chair")
    assert lie.shape == sit.shape == (8192, 6)
    on = {name: int(points.instance[int(np.argmax(m[:, 0]))]) for name, m in
          (("lie", lie), ("sit", sit))}
    assert on == {"lie": ids["bed"], "sit": ids["chair"]}
    bed, chair = points.instance == ids["bed"], points.instance == ids["chair"]
    # the pelvis channel is higher on the bed for lying and on the chair for sitting
    assert lie[bed, 0].mean() > sit[bed, 0].mean() + 0.1
    assert sit[chair, 0].mean() > lie[chair, 0].mean() + 0.1


def test_withheld_text_gives_one_map_for_both(bedroom):
    """Without the sentence the two requests are the same request: the difference above comes
    from the text, not from the sampling."""
    model, points, _ = bedroom
    a = model.predict(points, "lie down on the bed", text_blind=True)
    b = model.predict(points, "sit on the chair", text_blind=True)
    np.testing.assert_allclose(a, b, atol=1e-6)
