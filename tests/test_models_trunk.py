"""The AlexNet trunk: layer shapes of both sizes, rectangular (DFT) inputs, clear size errors."""

import pytest
import torch
from torch import nn

from mvvbench.models.trunk import AlexNetTrunk, LongitudeCircularConv2d, trunk_spec

RECIPE = {"representation": "spatial", "conv_widths": None, "dropout": 0.5, "norm": "lrn", "longitude_padding": "zeros"}


def make_trunk(arch: str, fc_width: int, **settings) -> AlexNetTrunk:
    """A trunk over 5-shell histograms: the paper's recipe (LRN, zero padding, dropout 0.5), ``settings`` replaced."""
    return AlexNetTrunk(5, **{**RECIPE, "arch": arch, "fc_width": fc_width, **settings})


def test_paper_trunk_has_the_layers_of_section_3_2_and_maps_227_input_to_fc_width():
    trunk = make_trunk("paper", 4096).eval()
    convs = [m for m in trunk.features if isinstance(m, nn.Conv2d)]
    assert [c.out_channels for c in convs] == [96, 256, 384, 384, 256]
    assert tuple(convs[0].weight.shape) == (96, 5, 11, 11) and convs[0].stride == (4, 4)
    assert tuple(convs[1].weight.shape) == (256, 48, 5, 5)  # the paper's 5 x 5 x 48 kernels
    assert sum(isinstance(m, nn.LocalResponseNorm) and m.size == 5 for m in trunk.features) == 2
    x = torch.rand(1, 5, 227, 227)
    with torch.no_grad():
        assert tuple(trunk.features(x).shape) == (1, 256, 6, 6)
        layers = trunk.layers(x)
    assert tuple(layers["fc1"].shape) == tuple(layers["fc2"].shape) == (1, 4096)


def test_adaptive_last_pool_equals_a_3x3_stride_2_pool_at_the_paper_size():
    x = torch.randn(2, 7, 13, 13)
    assert torch.equal(nn.AdaptiveMaxPool2d(6)(x), nn.MaxPool2d(3, stride=2)(x))


@pytest.mark.parametrize("fc_width", [1024, 4096])
def test_small_trunk_takes_spatial_and_dft_histograms(fc_width):
    trunk = make_trunk("small", fc_width).eval()
    with torch.no_grad():
        for shape in [(64, 64), (64, 33), (32, 17), (227, 114)]:
            assert tuple(trunk(torch.rand(3, 5, *shape)).shape) == (3, fc_width)


def test_fc_activations_are_after_relu_and_fc2_follows_fc1():
    trunk = make_trunk("small", 64, conv_widths=[4, 8, 8, 8, 8]).eval()
    with torch.no_grad():
        layers = trunk.layers(torch.randn(4, 5, 40, 40))
        assert (layers["fc1"] >= 0).all() and (layers["fc2"] >= 0).all()
        assert torch.allclose(layers["fc2"], trunk.fc2(layers["fc1"]))


def test_conv_widths_override_the_arch_widths_and_bad_widths_are_refused():
    trunk = make_trunk("small", 32, conv_widths=[4, 6, 8, 10, 12])
    assert [m.out_channels for m in trunk.features if isinstance(m, nn.Conv2d)] == [4, 6, 8, 10, 12]
    with pytest.raises(ValueError, match="5 positive conv widths"):
        trunk_spec("small", [4, 6, 8])
    with pytest.raises(ValueError, match="divisible by conv2_groups=2"):
        trunk_spec("paper", [95, 256, 384, 384, 256])
    with pytest.raises(ValueError, match="unknown trunk arch 'huge'"):
        trunk_spec("huge")


def test_too_small_histogram_names_the_minimum_size():
    trunk = make_trunk("small", 32)
    with pytest.raises(ValueError, match=r"each side needs >= 12 bins"):
        trunk(torch.rand(1, 5, 16, 9))
    with pytest.raises(ValueError, match=r"expected histograms \(B, 5, H, W\)"):
        trunk(torch.rand(1, 3, 64, 64))


def test_batch_norm_trunk_normalises_every_convolution_and_has_no_lrn():
    trunk = make_trunk("small", 32, conv_widths=[4, 6, 8, 10, 12], norm="batch")
    convs = [m for m in trunk.features if isinstance(m, nn.Conv2d)]
    norms = [m for m in trunk.features if isinstance(m, nn.BatchNorm2d)]
    assert [n.num_features for n in norms] == [c.out_channels for c in convs] == [4, 6, 8, 10, 12]
    assert all(c.bias is None for c in convs)  # the norm's shift replaces it
    assert not any(isinstance(m, nn.LocalResponseNorm) for m in trunk.features)
    with pytest.raises(ValueError, match="unknown norm 'group'"):
        make_trunk("small", 32, norm="group")


@pytest.mark.parametrize("shift", [1, 5, 13])
def test_circular_longitude_convolution_commutes_with_a_longitude_roll(shift):
    torch.manual_seed(0)
    conv = LongitudeCircularConv2d(3, 4, 5, padding=2)
    x = torch.randn(2, 3, 9, 16)
    with torch.no_grad():
        assert torch.allclose(conv(torch.roll(x, shift, dims=-1)), torch.roll(conv(x), shift, dims=-1), atol=1e-5)
        plain = nn.Conv2d(3, 4, 5, padding=2)
        plain.load_state_dict(conv.state_dict())
        # rows are zero-padded as usual: away from the longitude seam both agree
        assert torch.allclose(conv(x)[..., 2:-2], plain(x)[..., 2:-2], atol=1e-5)
        assert not torch.allclose(conv(x)[..., :2], plain(x)[..., :2], atol=1e-3)


def test_circular_padding_wraps_every_convolution_and_keeps_the_parameter_names():
    circular = make_trunk("small", 32, conv_widths=[4, 6, 8, 10, 12], longitude_padding="circular")
    zeros = make_trunk("small", 32, conv_widths=[4, 6, 8, 10, 12])
    assert sum(isinstance(m, LongitudeCircularConv2d) for m in circular.features) == 5
    assert {k: v.shape for k, v in circular.state_dict().items()} == {k: v.shape for k, v in zeros.state_dict().items()}
    with pytest.raises(ValueError, match="unknown longitude_padding 'reflect'"):
        make_trunk("small", 32, longitude_padding="reflect")


def test_a_dft_trunk_pads_with_zeros_whatever_longitude_padding_says():
    dft = make_trunk("small", 32, conv_widths=[4, 6, 8, 10, 12], representation="dft", longitude_padding="circular")
    assert dft.longitude_padding == "zeros" and not any(isinstance(m, LongitudeCircularConv2d) for m in dft.features)
    with pytest.raises(ValueError, match="unknown representation 'polar'"):
        make_trunk("small", 32, representation="polar")
