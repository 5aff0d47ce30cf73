"""NIQE against reference scores, the plain-numpy oracle, and on degenerate images.

Reference scores: BasicSR 1.4.2 (the source distribution on PyPI),
``basicsr.metrics.niqe.calculate_niqe(image, crop_border=0, input_order='HW')`` on the grey
test images of scikit-image 0.26 (``skimage.data``), run with numpy 2.4, scipy 1.17 and
torch 2.13 (CPU). ``BASICSR`` is that code as shipped (it filters in float32);
``BASICSR_FLOAT64`` the same code with its image and ``imresize`` in float64, as MATLAB computes.
BasicSR states its implementation gives the MATLAB release's score of its baboon.png to 1e-6
(5.7295763 vs 5.72957338).
"""

import numpy as np
import pytest
import skimage.data
from naive import metrics as naive

from vibes_ros.core.metrics import niqe
from vibes_ros.core.metrics.niqe import load_pristine_model, matlab_imresize_half

BASICSR = {
    'camera': 3.0962066193457405, 'coins': 3.6226717159368853, 'brick': 9.479599681810056,
    'grass': 6.492953323156375, 'gravel': 4.333703240190879, 'text': 10.197638378265921,
    'moon': 9.112051531111902, 'page': 8.812603528198817,
}
BASICSR_FLOAT64 = {
    'camera': 3.096202208122643, 'coins': 3.6226786663060913, 'brick': 9.480142488291525,
    'grass': 6.492924797799576, 'gravel': 4.333702060507515, 'text': 10.197597652323172,
    'moon': 9.113485412232684, 'page': 8.77141581919977,
}
#: Images whose exactly flat regions make the coefficients rounding residues (see niqe()).
FLAT_REGIONS = {'camera', 'moon', 'page'}


@pytest.mark.parametrize('name', sorted(BASICSR_FLOAT64))
def test_niqe_matches_the_float64_reference(name):
    score = niqe(getattr(skimage.data, name)())
    tolerance = 3e-2 if name in FLAT_REGIONS else 1e-8
    assert score == pytest.approx(BASICSR_FLOAT64[name], abs=tolerance)


@pytest.mark.parametrize('name', sorted(BASICSR))
def test_niqe_matches_basicsr_as_shipped(name):
    assert niqe(getattr(skimage.data, name)()) == pytest.approx(BASICSR[name], abs=3e-2)


@pytest.mark.parametrize('seed', range(3))
def test_niqe_matches_the_oracle_on_random_textures(seed):
    rng = np.random.default_rng(seed)
    image = rng.normal(128, 40, size=(200, 300)).clip(0, 255)
    image[:, 150:] = np.cumsum(rng.normal(0, 3, size=(200, 150)), axis=1) + 100
    assert niqe(image) == pytest.approx(naive.niqe(image, load_pristine_model()), rel=1e-9)


def test_half_resize_matches_the_dense_oracle():
    image = np.random.default_rng(5).random((37, 52)) * 255
    np.testing.assert_allclose(matlab_imresize_half(image), naive._imresize_half(image),
                               rtol=1e-12, atol=1e-9)


def test_degraded_images_score_worse():
    camera = skimage.data.camera().astype(np.float64)
    noisy = np.clip(camera + np.random.default_rng(0).normal(0, 25, camera.shape), 0, 255)
    blurred = camera.reshape(128, 4, 128, 4).mean(axis=(1, 3)).repeat(4, 0).repeat(4, 1)
    assert niqe(noisy) > niqe(camera) + 1
    assert niqe(blurred) > niqe(camera) + 1


def test_constant_image_is_undefined_and_bad_shapes_are_errors():
    assert np.isnan(niqe(np.full((192, 192), 128.0)))
    with pytest.raises(ValueError, match='at least 96x96'):
        niqe(np.zeros((95, 300)))
    with pytest.raises(ValueError, match='2-D grey image'):
        niqe(np.zeros((100, 100, 3)))
