"""metrics.compare: known values on constructed images, noise subtraction, masks, subsets, SSIM against Wang et al."""

import math

import numpy as np
import pytest
import torch

import metrics
from metrics import scores

MOMENTS = ["rmse", "relmse", "mae", "max_abs", "bias", "ref_noise", "noise_dominated", "rmse_raw", "relmse_raw",
           "n_pixels"]


def _square_mask(b, h, w, lo, hi):
    m = torch.zeros(b, h, w, dtype=torch.bool)
    m[:, lo:hi, lo:hi] = True
    return m


def test_constant_images_give_known_values():
    ref = torch.ones(2, 16, 16, 3)
    img = torch.full((2, 16, 16, 3), 1.1)
    mask = _square_mask(2, 16, 16, 4, 12)
    img[~mask] = 1e6                                      # background garbage must not count
    s = metrics.compare(img, ref, mask, metrics=MOMENTS)
    assert s["rmse"] == pytest.approx(0.1, rel=1e-6)
    assert s["relmse"] == pytest.approx(0.01 / 1.01, rel=1e-5)   # the +0.01 in the denominator
    assert s["mae"] == pytest.approx(0.1, rel=1e-6)
    assert s["max_abs"] == pytest.approx(0.1, rel=1e-6)
    assert s["bias"] == pytest.approx(0.1, rel=1e-5)
    assert s["ref_noise"] == 0.0 and s["noise_dominated"] is False
    assert s["n_pixels"] == 2 * 8 * 8


def test_relmse_plus_001_term_dominates_dark_pixels():
    # y = 0.1: y^2 + 0.01 = 0.02; (x - y)^2 = 0.01 -> 0.5, not the 1.0 of a plain relative error
    s = metrics.compare(torch.full((4, 4, 3), 0.2), torch.full((4, 4, 3), 0.1), metrics=["relmse"])
    assert s["relmse"] == pytest.approx(0.5, rel=1e-5)
    # black reference: relMSE = x^2 / 0.01
    s = metrics.compare(torch.full((4, 4, 3), 0.05), torch.zeros(4, 4, 3), metrics=["relmse", "bias"])
    assert s["relmse"] == pytest.approx(0.25, rel=1e-5)
    assert s["bias"] == math.inf


def test_bias_is_signed_and_pooled_over_channels_and_cameras():
    rng = np.random.default_rng(0)
    ref = torch.from_numpy(rng.uniform(0.2, 3.0, (3, 8, 8, 3)))
    s = metrics.compare(0.8 * ref, ref, metrics=["bias", "mae", "max_abs"])
    assert s["bias"] == pytest.approx(-0.2, abs=1e-12)
    assert s["mae"] == pytest.approx(float(0.2 * ref.mean()), rel=1e-12)
    assert s["max_abs"] == pytest.approx(float(0.2 * ref.max()), rel=1e-12)
    # per-channel bias: +0.3 on red only -> (mean x - mean y) / mean y over all values
    img = ref.clone()
    img[..., 0] += 0.3
    assert metrics.compare(img, ref, metrics=["bias"])["bias"] == pytest.approx(0.1 / float(ref.mean()), rel=1e-12)


def test_cameras_are_pooled_not_averaged():
    ref = torch.ones(2, 10, 10, 3)
    img = ref.clone()
    mask = torch.zeros(2, 10, 10, dtype=torch.bool)
    mask[0, :1, :] = True                 # camera 0: 10 pixels, error 1
    mask[1, :3, :] = True                 # camera 1: 30 pixels, no error
    img[0] += 1.0
    s = metrics.compare(img, ref, mask, metrics=["mae", "rmse"])
    assert s["mae"] == pytest.approx(10 / 40)           # a mean of per-camera means would give 0.5
    assert s["rmse"] == pytest.approx(math.sqrt(10 / 40))


def test_variance_is_subtracted_and_only_the_final_mean_is_clamped():
    ref = torch.ones(1, 6, 6, 3)
    img = torch.full((1, 6, 6, 3), 1.2)                 # (x - y)^2 = 0.04
    var = torch.full_like(ref, 0.01)
    s = metrics.compare(img, ref, ref_variance=var, metrics=MOMENTS)
    assert s["rmse"] == pytest.approx(math.sqrt(0.03), rel=1e-6)
    assert s["rmse_raw"] == pytest.approx(0.2, rel=1e-6)
    assert s["relmse"] == pytest.approx(0.03 / 1.01, rel=1e-5)
    assert s["relmse_raw"] == pytest.approx(0.04 / 1.01, rel=1e-5)
    assert s["ref_noise"] == pytest.approx(0.01 / 1.01, rel=1e-6)
    assert s["noise_dominated"] is True                  # 0.0099 > 0.1 * 0.0297
    # no per-pixel clamp: half the pixels below their noise (-0.01), half above (+0.03): mean 0.01
    var2 = torch.where(torch.arange(6).view(1, 6, 1, 1) < 3, 0.05, 0.01).expand(1, 6, 6, 3)
    s2 = metrics.compare(img, ref, ref_variance=var2, metrics=["rmse", "relmse"])
    assert s2["rmse"] == pytest.approx(math.sqrt(0.01), rel=1e-6)   # a per-pixel clamp would give sqrt(0.015)
    # the final mean is clamped at 0 when the error is below the noise everywhere
    s3 = metrics.compare(img, ref, ref_variance=torch.full_like(ref, 0.1), metrics=["rmse", "relmse",
                                                                                    "noise_dominated"])
    assert s3["rmse"] == 0.0 and s3["relmse"] == 0.0 and s3["noise_dominated"] is True


def test_ref_noise_equals_its_definition_on_the_foreground():
    rng = np.random.default_rng(1)
    ref = torch.from_numpy(rng.uniform(0.0, 2.0, (2, 12, 12, 3)))
    var = torch.from_numpy(rng.uniform(0.0, 1e-3, (2, 12, 12, 3)))
    mask = torch.from_numpy(rng.random((2, 12, 12)) < 0.6)
    s = metrics.compare(ref, ref, mask, var, metrics=["ref_noise", "relmse", "noise_dominated"])
    y, v = ref.numpy()[mask.numpy()], var.numpy()[mask.numpy()]
    assert s["ref_noise"] == pytest.approx(float(np.mean(v / (y * y + 0.01))), rel=1e-12)
    assert s["relmse"] == 0.0 and s["noise_dominated"] is True
    # a Reference-like object carries its variance
    class Ref:
        radiance, variance = ref, var
    assert metrics.compare(ref, Ref(), mask, metrics=["ref_noise"]) == {"ref_noise": s["ref_noise"]}


def test_noise_corrected_relmse_is_unbiased_on_noisy_references():
    """Many references = truth + Gaussian noise of known variance: the corrected relMSE averages to the true one."""
    rng = np.random.default_rng(2024)
    h = w = 64
    truth = rng.uniform(0.5, 2.0, (1, h, w, 3))
    err = 0.01 * rng.choice([-1.0, 1.0], truth.shape)            # mixed signs (module docstring of scores)
    img = torch.from_numpy(truth + err)
    sigma = 0.01
    var = torch.full(truth.shape, sigma ** 2, dtype=torch.float64)
    true_relmse = float(np.mean(err ** 2 / (truth ** 2 + 0.01)))
    corrected, raw = [], []
    for _ in range(200):
        ref = torch.from_numpy(truth + sigma * rng.standard_normal(truth.shape))
        corrected.append(metrics.compare(img, ref, ref_variance=var, metrics=["relmse"])["relmse"])
        raw.append(metrics.compare(img, ref, metrics=["relmse"])["relmse"])
    corrected, raw = np.array(corrected), np.array(raw)
    se_c = corrected.std(ddof=1) / math.sqrt(corrected.size)
    se_r = raw.std(ddof=1) / math.sqrt(raw.size)
    assert abs(corrected.mean() - true_relmse) < 3 * se_c
    assert raw.mean() - true_relmse > 20 * se_r                    # uncorrected: biased up by ~ ref_noise
    assert raw.mean() - true_relmse == pytest.approx(float(np.mean(sigma ** 2 / (truth ** 2 + 0.01))), rel=0.05)


def test_noise_corrected_rmse_is_unbiased_in_mse():
    rng = np.random.default_rng(7)
    truth = rng.uniform(0.5, 2.0, (1, 32, 32, 3))
    err = 0.02 * rng.standard_normal(truth.shape)
    img = torch.from_numpy(truth + err)
    sigma = 0.03
    var = torch.full(truth.shape, sigma ** 2, dtype=torch.float64)
    mse = np.array([metrics.compare(img, torch.from_numpy(truth + sigma * rng.standard_normal(truth.shape)),
                                    ref_variance=var, metrics=["rmse"])["rmse"] ** 2 for _ in range(200)])
    assert abs(mse.mean() - np.mean(err ** 2)) < 3 * mse.std(ddof=1) / math.sqrt(mse.size)


def test_background_is_ignored_by_every_metric():
    rng = np.random.default_rng(3)
    ref = torch.zeros(2, 40, 40, 3, dtype=torch.float64)
    mask = _square_mask(2, 40, 40, 10, 30)
    ref[mask] = torch.from_numpy(rng.uniform(0.1, 2.0, (int(mask.sum()), 3)))
    img = ref * torch.from_numpy(rng.uniform(0.9, 1.1, ref.shape))
    clean = metrics.compare(img, ref, mask)
    dirty_img = img.clone()
    dirty_img[~mask] = torch.from_numpy(rng.uniform(0, 100, (int((~mask).sum()), 3)))
    dirty_img[0, 0, 0] = float("nan")
    dirty = metrics.compare(dirty_img, ref, mask)
    assert dirty == clean
    # and the foreground is not: an error inside changes them
    img2 = img.clone()
    img2[0, 20, 20] += 1.0
    assert metrics.compare(img2, ref, mask, metrics=["max_abs"])["max_abs"] > clean["max_abs"]


def test_metric_subset_and_unknown_names(monkeypatch):
    ref = torch.rand(1, 8, 8, 3, generator=torch.Generator().manual_seed(0)) + 0.1
    assert list(metrics.compare(ref * 1.1, ref, metrics=["rmse"])) == ["rmse"]
    assert list(metrics.compare(ref, ref, metrics=["ssim", "rmse"])) == ["rmse", "ssim"]   # KNOWN_METRICS order
    assert list(metrics.compare(ref, ref)) == list(metrics.KNOWN_METRICS)
    with pytest.raises(ValueError, match=r"unknown metric\(s\) 'flop'.*known: rmse, relmse"):
        metrics.compare(ref, ref, metrics=["rmse", "flop"])
    # the slow metrics are not computed unless asked
    import flip_evaluator
    import kornia

    def boom(*a, **k):
        raise AssertionError("computed a metric that was not asked for")
    monkeypatch.setattr(flip_evaluator, "evaluate", boom)
    monkeypatch.setattr(kornia.metrics, "ssim", boom)
    s = metrics.compare(ref * 1.1, ref, metrics=["rmse", "relmse", "psnr", "bias", "ref_noise", "noise_dominated"])
    assert set(s) == {"rmse", "relmse", "psnr", "bias", "ref_noise", "noise_dominated"}
    with pytest.raises(AssertionError, match="not asked"):
        metrics.compare(ref * 1.1, ref, metrics=["flip"])


def test_shapes_and_bad_inputs():
    ref = torch.ones(8, 8, 3)
    s = metrics.compare(ref * 1.5, ref, torch.ones(8, 8, dtype=torch.bool), metrics=["mae"])     # [H, W, 3]
    assert s["mae"] == pytest.approx(0.5)
    assert metrics.compare(np.ones((8, 8, 3)) * 1.5, np.ones((8, 8, 3)), metrics=["mae"]) == s   # numpy too
    with pytest.raises(ValueError, match="does not match"):
        metrics.compare(torch.ones(1, 8, 8, 3), torch.ones(1, 8, 9, 3))
    with pytest.raises(ValueError, match="mask"):
        metrics.compare(ref, ref, torch.ones(1, 8, 9, dtype=torch.bool))
    with pytest.raises(ValueError, match="no foreground"):
        metrics.compare(ref, ref, torch.zeros(8, 8, dtype=torch.bool))
    bad = ref.clone()
    bad[2, 2, 1] = float("nan")
    with pytest.raises(ValueError, match="img has 1 NaN"):
        metrics.compare(bad, ref)
    with pytest.raises(ValueError, match="ref has 1 NaN"):
        metrics.compare(ref, bad)
    with pytest.raises(ValueError, match="non-negative"):
        metrics.compare(ref, ref, ref_variance=-torch.ones(8, 8, 3))


def test_p99_is_the_references_foreground_luminance_percentile():
    h, w = 10, 10
    vals = torch.arange(100, dtype=torch.float64).reshape(1, h, w, 1)
    ref = vals.expand(1, h, w, 3).clone()                       # grey: luminance = value (weights sum to 1)
    assert metrics.reference_p99(ref) == pytest.approx(np.percentile(np.arange(100), 99))   # 98.01
    mask = torch.ones(1, h, w, dtype=torch.bool)
    mask[0, 9, :] = False                                        # drop 90..99
    big = ref.clone()
    big[~mask] = 1e9                                             # background: ignored
    assert metrics.reference_p99(big, mask) == pytest.approx(np.percentile(np.arange(90), 99))
    green = torch.zeros(1, 2, 2, 3)
    green[..., 1] = 1.0
    assert metrics.reference_p99(green) == pytest.approx(0.7152)                          # Rec. 709 weights
    assert metrics.reference_p99(torch.zeros(1, 2, 2, 3)) == 1.0                          # black: defined


def _srgb(c):
    return 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055


def test_tonemap_is_srgb_of_clipped_ratio():
    p99 = 4.0
    x = torch.tensor([[0.0, 1.0, 2.0], [4.0, 8.0, -1.0], [0.004, 0.01, 3.0]], dtype=torch.float64)
    out = metrics.tonemap(x, p99)
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32
    expected = [[_srgb(min(max(v / p99, 0.0), 1.0)) for v in row] for row in x.tolist()]
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-6)
    assert isinstance(metrics.tonemap(x.numpy(), p99), np.ndarray)
    with pytest.raises(ValueError, match="p99"):
        metrics.tonemap(x, 0.0)


def test_psnr_of_a_known_mse_on_the_tonemapped_image():
    ref = torch.full((1, 8, 8, 3), 2.0)                          # p99 = 2 -> T(ref) = 1
    img = torch.full((1, 8, 8, 3), 1.0)                          # T(img) = sRGB(0.5)
    s = metrics.compare(img, ref, metrics=["psnr", "p99"])
    assert s["p99"] == pytest.approx(2.0)
    mse = (1.0 - _srgb(0.5)) ** 2
    assert s["psnr"] == pytest.approx(-10 * math.log10(mse), abs=1e-4)   # 11.537 dB
    # the reference's p99 for both: a too-bright image saturates, it is not renormalised
    assert metrics.compare(2 * ref, ref, metrics=["psnr"])["psnr"] == math.inf
    assert metrics.compare(ref, ref, metrics=["psnr"])["psnr"] == math.inf


def _wang_ssim_valid(a, b):
    """Wang et al. 2004 SSIM map, 11-tap Gaussian window (sigma 1.5), 'valid' region, numpy float64, [H, W]."""
    k = np.arange(11) - 5
    g = np.exp(-k ** 2 / (2 * 1.5 ** 2))
    g /= g.sum()
    win = np.outer(g, g)

    def filt(x):
        v = np.lib.stride_tricks.sliding_window_view(x, (11, 11))
        return np.einsum("ijkl,kl->ij", v, win)
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    mu_a, mu_b = filt(a), filt(b)
    s_aa, s_bb, s_ab = filt(a * a) - mu_a ** 2, filt(b * b) - mu_b ** 2, filt(a * b) - mu_a * mu_b
    return ((2 * mu_a * mu_b + c1) * (2 * s_ab + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (s_aa + s_bb + c2))


def test_ssim_is_one_for_identical_images_and_matches_wang_et_al():
    rng = np.random.default_rng(5)
    h = w = 40
    ref = torch.from_numpy(rng.uniform(0.0, 1.0, (1, h, w, 3)) ** 2 * 3)
    assert metrics.compare(ref, ref, metrics=["ssim"])["ssim"] == pytest.approx(1.0, abs=1e-12)
    black = torch.zeros(1, h, w, 3)
    assert metrics.compare(black, black, metrics=["ssim"])["ssim"] == pytest.approx(1.0, abs=1e-12)
    # a constructed case: noise inside the mask only, the mask 5 pixels (half a window) in from the border,
    # so that every foreground window lies inside the frame and kornia's map equals the 'valid' one
    mask = _square_mask(1, h, w, 5, h - 5)
    img = ref.clone()
    img[mask] *= torch.from_numpy(rng.uniform(0.2, 1.8, (int(mask.sum()), 3)))
    s = metrics.compare(img, ref, mask, metrics=["ssim", "p99"])
    ta, tb = metrics.tonemap(img[0].numpy(), s["p99"]), metrics.tonemap(ref[0].numpy(), s["p99"])
    oracle = np.mean([_wang_ssim_valid(ta[..., c].astype(np.float64), tb[..., c].astype(np.float64))
                      for c in range(3)])
    assert oracle < 0.95, oracle
    assert s["ssim"] == pytest.approx(oracle, abs=1e-6)
    # the background is shared, and averaged out
    m = metrics.ssim_map(img, ref, mask)
    assert m.shape == (1, h, w, 3)


def test_aces_xmax_reaches_085():
    c = scores._ACES
    x = scores._aces_xmax()
    assert (c[0] * x * x + c[1] * x + c[2]) / (c[3] * x * x + c[4] * x + c[5]) == pytest.approx(0.85, abs=1e-12)


def test_relmse_is_compares_estimate_unclamped():
    """metrics.relmse is the noise-subtracted relMSE that compare reports, signed (not clamped at 0)."""
    g = torch.Generator().manual_seed(3)
    y = torch.rand(2, 6, 5, 3, generator=g, dtype=torch.float64) + 0.1
    x = y + 0.05 * torch.randn(2, 6, 5, 3, generator=g, dtype=torch.float64)
    mask = torch.rand(2, 6, 5, generator=g) > 0.3
    var = torch.full_like(y, 1e-4)
    want = float((((x - y) ** 2 - var) / (y * y + 0.01))[mask].mean())
    assert abs(metrics.relmse(x, y, mask, var) - want) < 1e-12
    assert abs(metrics.relmse(x, y, mask, var) - metrics.compare(x, y, mask, var)["relmse"]) < 1e-9
    assert metrics.relmse(y, y, mask, var) < 0                      # pure noise: negative, unclamped
