"""The full MoCha-V2 network with a tiny timm backbone, on CPU, at small sizes."""

import contextlib
import json
import math

import pytest
import timm
import torch
import torch.nn.functional as F

from mocha import MoChaConfig, MoChaV2, winograd
from mocha.layers import Conv3d, plain_kernels
from mocha.mcga import MotifCorrelationGraph
from mocha.volumes import CorrLookup, MotifVolume, groupwise_correlation

TINY = MoChaConfig(
    backbone="test_efficientnet", feature_dims=(32, 16, 16, 16), context_dims=(16, 16, 16),
    hidden_dims=(16, 16, 16), max_disp=32, volume_dims=(4, 4, 8, 8), motion_dim=16,
    remp_dim=8, train_iters=2, valid_iters=3,
)


def tiny(**changes) -> MoChaV2:
    torch.manual_seed(0)
    return MoChaV2(MoChaConfig(**{**dict(TINY), **changes}))


def pair(h=64, w=128, disp=4, seed=0):
    """A textured left image and the right image it implies for constant disparity
    ``disp`` (right[u] = left[u + disp]), values in [0, 255]."""
    gen = torch.Generator().manual_seed(seed)
    base = torch.rand(1, 3, h // 4, (w + disp) // 4 + 1, generator=gen)
    wide = F.interpolate(base, size=(h, w + disp), mode="bilinear", align_corners=False)
    wide = wide + 0.2 * torch.rand(1, 3, h, w + disp, generator=gen)
    return 200 * wide[..., :w], 200 * wide[..., disp:]


def rotated_calib(batch=1, f=100.0):
    a = torch.tensor(0.03)
    r = torch.tensor([[torch.cos(a), 0, torch.sin(a)], [0, 1, 0], [-torch.sin(a), 0, torch.cos(a)]])
    k = torch.tensor([[f, 0, 64.0], [0, f, 32.0], [0, 0, 1]])
    calib = {"K0": k, "K1": k, "R": r, "T": torch.tensor([-0.2, 0.0, 0.0])}
    return {key: v.expand(batch, *v.shape).clone() for key, v in calib.items()}


def test_forward_backward_every_trainable_parameter_gets_a_gradient():
    model = tiny().train()
    left, right = pair()
    d0, preds = model(left, right, calib=rotated_calib(), iters=2)
    assert d0.shape == (1, 1, 64, 128) and len(preds) == 2
    assert all(p.shape == (1, 1, 64, 128) and p.dtype == torch.float32 for p in preds)
    loss = d0.abs().mean() + sum(p.abs().mean() for p in preds)
    loss.backward()
    missing = [n for n, p in model.named_parameters()
               if p.requires_grad and (p.grad is None or not p.grad.abs().sum() > 0)]
    assert not missing, f"no gradient: {missing}"
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


@pytest.mark.parametrize("size", [(61, 97), (33, 65)])
def test_odd_sizes_keep_the_input_shape(size):
    model = tiny()
    left, right = torch.rand(2, 3, *size) * 255, torch.rand(2, 3, *size) * 255
    d0, preds = model.train()(left, right, iters=1)
    assert d0.shape == (2, 1, *size) and preds[0].shape == (2, 1, *size)
    with torch.no_grad():
        out = model.eval()(left, right, iters=2)
    assert out.shape == (2, 1, *size)
    assert torch.isfinite(out).all()


def test_eval_returns_final_disparity_only_and_default_iterations():
    model = tiny()
    left, right = pair(seed=1)
    d0, preds = model.train()(left, right)
    assert len(preds) == TINY.train_iters and d0.shape == preds[0].shape
    with torch.no_grad():
        out = model.eval()(left, right, calib=rotated_calib())
    assert isinstance(out, torch.Tensor) and out.shape == (1, 1, 64, 128)
    assert torch.isfinite(out).all()


def test_image_range_flag():
    """image_max=1 on images/255 is the same network as image_max=255 on images."""
    m255 = tiny().eval()
    m1 = tiny(image_max=1.0).eval()
    m1.load_state_dict(m255.state_dict())
    left, right = pair()
    with torch.no_grad():
        torch.testing.assert_close(m1(left / 255, right / 255, iters=2),
                                   m255(left, right, iters=2), rtol=1e-4, atol=1e-4)


def test_remp_modes_use_calibration_only_in_camera_mode():
    left, right = pair()
    calib = rotated_calib()
    camera = tiny(remp="camera").eval()
    shift = tiny(remp="shift").eval()
    off = tiny(remp="off").eval()
    assert off.remp is None and not any(n.startswith("remp.") for n, _ in off.named_parameters())
    with torch.no_grad():
        with_cal, without = camera(left, right, calib=calib, iters=1), camera(left, right, iters=1)
        assert (with_cal - without).abs().max() > 1e-6  # the rotation changes E
        torch.testing.assert_close(shift(left, right, calib=calib, iters=1),
                                   shift(left, right, iters=1))
        # without calibration "camera" falls back to the rectified identity model
        shift.load_state_dict(camera.state_dict())
        torch.testing.assert_close(shift(left, right, iters=1), without)


@pytest.mark.parametrize("changes", [
    {"motif": "none"}, {"cc_conv": "volume"}, {"combine": "group"},
    {"motif_norm": "nodes"}, {"lfe_pool": "local"}, {"mask_dim": 8},
])
def test_ablations_and_options_run(changes):
    model = tiny(**changes)
    left, right = pair()
    d0, preds = model.train()(left, right, iters=1)
    (d0.mean() + preds[-1].mean()).backward()
    assert torch.isfinite(preds[-1]).all()
    if changes == {"motif": "none"}:
        assert model.volume.mcg is None and model.volume.out_channels == TINY.groups
    if changes == {"combine": "group"}:
        assert model.volume.out_channels == TINY.groups
    if changes == {"mask_dim": 8}:  # the convex-upsampling head's hidden width
        assert model.update.mask[0].out_channels == 8 == model.update.mask[2].in_channels


def test_loss_decreases_on_a_fixed_pair():
    """A few AdamW steps on one pair with constant disparity 4 lower the loss of Eq. 11."""
    model = tiny().train()
    left, right = pair(disp=4, seed=3)
    gt = torch.full((1, 1, 64, 128), 4.0)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)

    def loss_fn():
        d0, preds = model(left, right, iters=2)
        n = len(preds)
        loss = F.smooth_l1_loss(d0, gt)
        return loss + sum(0.9 ** (n - k - 1) * (p - gt).abs().mean() for k, p in enumerate(preds))

    losses = []
    for _ in range(6):
        opt.zero_grad()
        loss = loss_fn()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.8 * losses[0], losses


def assert_loaded_and_frozen(model: MoChaV2, reference: dict) -> None:
    """The backbone holds ``reference``'s weights and is frozen as the paper freezes it:
    the stem and every kept block get no gradient and keep their batch-norm statistics
    (eval mode) while the decoder trains."""
    backbone = model.features.backbone
    for name, tensor in backbone.state_dict().items():
        torch.testing.assert_close(tensor, reference[name], rtol=0, atol=0)
    assert not any(p.requires_grad for p in backbone.parameters())
    assert not any(m.training for m in backbone.modules())  # frozen BN statistics
    assert model.features.up4.training
    stats = {k: v.clone() for k, v in backbone.state_dict().items() if "running" in k}
    left, right = pair()
    d0, preds = model(left, right, iters=1)
    (d0.mean() + preds[-1].mean()).backward()
    assert all(p.grad is None for p in backbone.parameters())
    assert model.features.out4.weight.grad is not None
    for k, v in stats.items():
        torch.testing.assert_close(backbone.state_dict()[k], v, rtol=0, atol=0)


def test_local_backbone_weights_are_loaded_and_frozen(tmp_path):
    torch.manual_seed(1)
    ref = timm.create_model("test_efficientnet", pretrained=False)
    path = tmp_path / "test_efficientnet.pth"
    torch.save(ref.state_dict(), path)
    assert_loaded_and_frozen(tiny(backbone_weights=str(path)).train(), ref.state_dict())


def test_a_checkpoint_trained_from_a_weights_file_evaluates_without_that_file(tmp_path):
    """``train.evaluate.load_model`` rebuilds the model from the checkpoint alone: the
    backbone weights file the run started from may be gone (or on another machine)."""
    from train import checkpoint
    from train.evaluate import load_model

    torch.manual_seed(3)
    weights = tmp_path / "test_efficientnet.pth"
    torch.save(timm.create_model("test_efficientnet", pretrained=False).state_dict(), weights)
    model = tiny(backbone_weights=str(weights)).eval()
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda _: 1.0)
    checkpoint.save(tmp_path / "last.pt", 0, model, opt, sched, torch.amp.GradScaler("cpu"),
                    {"model": model.config.model_dump()})
    weights.unlink()
    loaded = load_model(tmp_path / "last.pt")
    left, right = pair()
    with torch.no_grad():
        torch.testing.assert_close(loaded(left, right, iters=2), model(left, right, iters=2),
                                   rtol=0, atol=0)


def test_hub_backbone_weights_come_from_timms_cache(tmp_path, monkeypatch):
    """``backbone_weights="hub"`` is ``timm.create_model(name, pretrained=True)``: timm
    resolves the Hugging Face hub id of the model's default weights and reads them from
    the hub cache. The cache is laid out here as a pre-fetch leaves it
    (``models--timm--<name>.<tag>/snapshots/<commit>/model.safetensors``), in offline
    mode, as on a cluster without network."""
    from huggingface_hub import constants
    from safetensors.torch import save_file

    torch.manual_seed(2)
    ref = timm.create_model("test_efficientnet", pretrained=False)
    repo = tmp_path / ("models--" + ref.pretrained_cfg["hf_hub_id"].replace("/", "--"))
    commit = "0" * 40
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text(commit)
    (repo / "snapshots" / commit).mkdir(parents=True)
    save_file({k: v.contiguous() for k, v in ref.state_dict().items()},
              repo / "snapshots" / commit / "model.safetensors")
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path))
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    assert_loaded_and_frozen(tiny(backbone_weights="hub").train(), ref.state_dict())


def test_backbone_weights_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"missing\.pth"):
        tiny(backbone_weights=str(tmp_path / "missing.pth"))
    wrong = tmp_path / "wrong.pth"  # another architecture's checkpoint: never a partial load
    torch.save(timm.create_model("mobilenetv2_100").state_dict(), wrong)
    with pytest.raises(RuntimeError):
        tiny(backbone_weights=str(wrong))


def test_backbone_stops_at_the_first_stride_32_stage():
    """tf_efficientnetv2_l as MoCha-Stereo V1 uses it: blocks[0..5], the 1/32 feature
    from the 384-channel stage; the 640-channel blocks[6] is not part of the model."""
    from mocha.features import FeatureNetwork

    model = MoChaV2()
    assert len(model.features.backbone.blocks) == 6 and model.features.taps == [2, 3, 5, 6]
    assert model.features.top[0].in_channels == 384
    params = sum(p.numel() for p in model.parameters())
    assert params <= 97.2e6, params  # at most MoCha-Stereo V1's 97.2 M
    # mobilenetv2_100 has the same stage layout: "last32" keeps its last stage (320 ch)
    first = FeatureNetwork("mobilenetv2_100", TINY.feature_dims)
    last = FeatureNetwork("mobilenetv2_100", TINY.feature_dims, stop="last32")
    assert (len(first.backbone.blocks), first.top[0].in_channels) == (6, 160)
    assert (len(last.backbone.blocks), last.top[0].in_channels) == (7, 320)
    with torch.no_grad():
        feats = first.eval()(torch.zeros(1, 3, 64, 96))
    assert [f.shape[-2:] for f in feats] == [(16, 24), (8, 12), (4, 6), (2, 3)]


@pytest.mark.parametrize("changes,winograd_all", [
    ({}, False), ({}, True), ({"cc_conv": "volume", "combine": "group"}, False),
    ({"motif": "none", "corr_levels": 3, "corr_radius": 2}, False)])
def test_fast_kernels_keep_outputs_and_gradients_on_a_fixed_seed(changes, winograd_all,
                                                                  monkeypatch):
    """The optimised kernels (group-wise correlation as a matrix product, banded motif
    convolution, split 3D convolutions, padded lookup, F(2x2, 3x3) gate convolutions)
    give the outputs and gradients of the same model with them switched off
    (``plain_kernels``), up to float rounding. ``winograd_all``: the tiny model's gate
    convolutions (16 to 48 channels) take the F(2x2, 3x3) path too."""
    if winograd_all:
        monkeypatch.setattr(winograd, "MIN_CHANNELS", 1)
        gates = [m for m in tiny().modules() if isinstance(m, winograd.WinogradConv2d)]
        assert len(gates) == 3  # the LSTM gates at 1/4, 1/8, 1/16
        assert all(m._winograd(torch.zeros(1, m.in_channels, 4, 4)) for m in gates)
    left, right = pair(disp=5, seed=2)
    calib = rotated_calib()
    runs = []
    for plain in (False, True):
        model = tiny(**changes).train()
        with plain_kernels() if plain else contextlib.nullcontext():
            d0, preds = model(left, right, calib=calib, iters=3)
            loss = d0.abs().mean() + sum((k + 1) * p.abs().mean() for k, p in enumerate(preds))
            loss.backward()
            with torch.no_grad():
                out = model.eval()(left, right, calib=calib, iters=4)
        grads = {n: p.grad for n, p in model.named_parameters() if p.grad is not None}
        runs.append(([d0.detach(), *[p.detach() for p in preds], out], grads))
    (fast, fast_grads), (ref, ref_grads) = runs
    for a, b in zip(fast, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)
    assert fast_grads.keys() == ref_grads.keys()
    # absolute floor: some gradients are zero analytically (the classifier bias, a
    # constant shift under the disparity softmax) and hold float noise only
    floor = 1e-5 * max(g.abs().max().item() for g in ref_grads.values())
    for name, g in ref_grads.items():
        torch.testing.assert_close(fast_grads[name], g, rtol=1e-3, atol=floor, msg=name)


@pytest.mark.parametrize("stride,shape", [(1, (1, 3, 8, 5, 6)), (2, (1, 4, 8, 6, 4)),
                                          (1, (1, 2, 7, 4, 4)), (1, (2, 3, 4, 4, 4))])
def test_split_conv3d_is_the_3d_convolution(stride, shape):
    """mocha.layers.Conv3d (a batch of one run as two depth halves) against
    F.conv3d: values and gradients (odd output depth and batch 2 take the plain path)."""
    torch.manual_seed(3)
    conv = Conv3d(shape[1], 5, 3, stride, 1)
    x = torch.randn(shape, requires_grad=True)
    out = conv(x)
    want = F.conv3d(x, conv.weight, conv.bias, stride, 1)
    torch.testing.assert_close(out, want)
    grad = torch.randn_like(want)
    got = torch.autograd.grad(out, (x, conv.weight, conv.bias), grad)
    ref = torch.autograd.grad(want, (x, conv.weight, conv.bias), grad)
    for a, b in zip(got, ref, strict=True):  # weight gradients: sums over every position
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


def test_motif_feature_conv_is_the_3d_convolution():
    """The banded 2D form of Eq. 4's 3DConv equals the 3x3x3 convolution over
    (channel, row, column) of each group, zero-padded."""
    torch.manual_seed(4)
    volume = MotifVolume(4, 8, MotifCorrelationGraph(4))
    f = torch.randn(2, 12, 5, 7, requires_grad=True)
    out = volume._feature_conv(f)
    want = F.conv3d(f.reshape(8, 1, 3, 5, 7), volume.conv.weight, volume.conv.bias, 1, 1)
    torch.testing.assert_close(out, want.reshape(2, 12, 5, 7))
    torch.testing.assert_close(torch.autograd.grad(out.square().sum(), f)[0],
                               torch.autograd.grad(want.square().sum(), f)[0])


def test_lookup_samples_linearly_with_zeros_outside():
    """CorrLookup against a direct evaluation: linear interpolation along disparity of
    the GEV (and along the width of the correlation), zero outside the volume, for
    disparities inside, beyond and below the range."""
    torch.manual_seed(5)
    gev, fl, fr = torch.randn(1, 2, 8, 2, 6), torch.randn(1, 4, 2, 6), torch.randn(1, 4, 2, 6)
    disp = torch.tensor([[[[0.0, 2.5, 7.75, 9.0, -1.5, 3.2], [6.9, 0.4, 12.0, 1.0, 5.5, -0.2]]]])
    out = CorrLookup(gev, fl, fr, levels=1, radius=1)(disp)  # (1, 3 * (2 + 1), 2, 6)
    corr = torch.einsum("chw,chv->hwv", fl[0], fr[0]) / 4

    def lerp(values, pos):
        i = math.floor(pos)
        at = [values[j] if 0 <= j < len(values) else 0.0 for j in (i, i + 1)]
        return at[0] * (1 - (pos - i)) + at[1] * (pos - i)

    for h in range(2):
        for w in range(6):
            d = disp[0, 0, h, w].item()
            want = [lerp(gev[0, c, :, h, w].tolist(), d + dx)
                    for c in range(2) for dx in (-1, 0, 1)]
            want += [lerp(corr[h, w].tolist(), w - d + dx) for dx in (-1, 0, 1)]
            torch.testing.assert_close(out[0, :, h, w], torch.tensor(want))


def test_cpu_bf16_autocast_gives_finite_float32():
    model = tiny().eval()
    left, right = pair()
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        out = model(left, right, calib=rotated_calib(), iters=2)
    assert out.dtype == torch.float32 and torch.isfinite(out).all()


def test_bad_inputs_raise_clear_errors():
    model = tiny().eval()
    left, right = pair()
    with pytest.raises(ValueError, match="right"):
        model(left, right[..., :64])
    with pytest.raises(ValueError, match="'K1'"):
        model(left, right, calib={k: v for k, v in rotated_calib().items() if k != "K1"})
    with pytest.raises(ValueError, match="motif"):
        MoChaConfig(motif="wavelet")
    with pytest.raises(ValueError, match="feature_dims"):
        MoChaConfig(feature_dims=(20, 16, 16, 16))
    with pytest.raises(ValueError, match="max_disp"):
        MoChaConfig(max_disp=100)
    with pytest.raises(ValueError, match=r"mask_dim\n.*greater than or equal to 1"):
        MoChaConfig(mask_dim=0)
    with pytest.raises(ValueError, match=r"lfe_kernel\n.*must be odd"):
        MoChaConfig(lfe_kernel=4)
    with pytest.raises(ValueError, match=r"depth\n.*Extra inputs are not permitted"):
        MoChaConfig.model_validate({"depth": 3})
    for bad in ({"max_disp": True}, {"groups": "8"}, {"image_max": True},
                {"feature_dims": (32, 16, 16)}, {"tie_rtol": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            MoChaConfig(**bad)
    assert MoChaConfig(image_max=1).image_max == 1.0  # an int for a float is fine


def test_config_round_trips_through_plain_data():
    data = json.loads(json.dumps(TINY.model_dump()))  # tuples become lists
    assert MoChaConfig.model_validate(data) == TINY


@pytest.mark.parametrize("levels", [5, 12])
def test_groupwise_correlation_matches_definition(levels):
    """Cg[g, d, h, w] = mean over group g of fl[c, h, w] * fr[c, h, w - d], zero where
    w - d < 0, including disparity ranges wider than the image (levels > W)."""
    fl, fr = torch.randn(2, 8, 3, 7), torch.randn(2, 8, 3, 7)
    vol = groupwise_correlation(fl, fr, levels, groups=4)
    assert vol.shape == (2, 4, levels, 3, 7)
    for d in range(levels):
        for x in range(7):
            want = ((fl[..., x] * fr[..., x - d]).reshape(2, 4, 2, 3).mean(2) if x >= d
                    else torch.zeros(2, 4, 3))
            torch.testing.assert_close(vol[:, :, d, :, x], want)


def test_motif_graphs_of_an_image():
    model = tiny().eval()
    left, _ = pair()
    graphs = model.motif_graphs(left)
    n = TINY.feature_dims[0] // TINY.groups
    assert graphs.weights.shape[:2] == (1, TINY.groups) and graphs.weights.shape[-1] == n
    torch.testing.assert_close(graphs.weights.sum(-1), torch.full(graphs.weights.shape[:-1],
                                                                  float(n)))
    # (64, 128) -> 1/4 (16, 32) -> bands 8x16 (3 of them) and 4x8 (4): 3x6 and 2x3 windows
    assert graphs.weights.shape[2] == 3 * 3 * 6 + 4 * 2 * 3
