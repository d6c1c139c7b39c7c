"""Real spherical harmonics: convention, orthonormality, projection, zonal convolution, rotation."""

import math

import numpy as np
import pytest
import torch

from shadelab.lighting import sh

F64 = torch.float64


def _random_dirs(n, seed=0, dtype=F64):
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g, dtype=F64)
    return (d / d.norm(dim=1, keepdim=True)).to(dtype)


def _random_rotation(seed):
    g = torch.Generator().manual_seed(seed)
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=F64))
    q = q * torch.sign(torch.diagonal(r))
    if torch.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def test_convention_against_scipy_without_condon_shortley():
    """Polar axis +Y, azimuth atan2(x, z), no (-1)^m: scipy's complex Y_l^m with the phase removed."""
    special = pytest.importorskip("scipy.special")
    d = _random_dirs(50, seed=1)
    theta = torch.acos(d[:, 1]).numpy()
    phi = torch.atan2(d[:, 0], d[:, 2]).numpy()
    ours = sh.sh_eval(d, 9).numpy()
    for l in range(9):
        for m in range(-l, l + 1):
            c = special.sph_harm_y(l, abs(m), theta, phi) * (-1) ** abs(m)
            ref = c.real if m == 0 else math.sqrt(2) * (c.real if m > 0 else c.imag)
            np.testing.assert_allclose(ours[:, l * l + l + m], ref, atol=1e-12, err_msg=f"l={l} m={m}")


def test_band_one_is_x_y_z():
    d = _random_dirs(10, seed=2)
    y = sh.sh_eval(d, 2)
    c = math.sqrt(3 / (4 * math.pi))
    torch.testing.assert_close(y[:, 0], torch.full((10,), 0.5 / math.sqrt(math.pi), dtype=F64))
    torch.testing.assert_close(y[:, 1:], c * d)


@pytest.mark.parametrize("dtype,tol", [(F64, 1e-12), (torch.float32, 2e-5)])
def test_orthonormal_by_quadrature_up_to_eight_bands(dtype, tol):
    dirs, w = sh.sphere_quadrature(8, 16)            # exact for products of degree <= 14
    y = sh.sh_eval(dirs.to(dtype), 8).to(F64)
    gram = (y * w[:, None]).T @ y
    assert (gram - torch.eye(64, dtype=F64)).abs().max() < tol


def test_high_bands_stay_orthonormal():
    dirs, w = sh.sphere_quadrature(16)
    y = sh.sh_eval(dirs, 16)
    assert (((y * w[:, None]).T @ y) - torch.eye(256, dtype=F64)).abs().max() < 1e-11


def test_projection_recovers_band_limited_function_exactly():
    g = torch.Generator().manual_seed(3)
    c = torch.randn(16, 3, generator=g, dtype=F64)                      # 4 bands
    f = lambda d: sh.sh_eval(d, 4) @ c                                  # noqa: E731
    dirs, w = sh.sphere_quadrature(7, 14)                               # exact to degree 13 >= 3 + 6
    got = sh.sh_project(f, dirs, w, 7)
    torch.testing.assert_close(got[:16], c, atol=1e-12, rtol=0)
    assert got[16:].abs().max() < 1e-12
    # the values form of the same call
    torch.testing.assert_close(sh.sh_project(f(dirs), dirs, w, 4), c, atol=1e-12, rtol=0)


def test_clamped_cosine_coefficients_against_numerical_integration():
    from scipy.integrate import quad
    from scipy.special import eval_legendre

    a = sh.zonal_convolution_coeffs(13)
    assert a[0] == pytest.approx(math.pi) and a[1] == pytest.approx(2 * math.pi / 3)
    assert a[2] == pytest.approx(math.pi / 4)
    for l in range(13):
        # A^_l = sqrt(4 pi / (2l + 1)) * (zonal SH coefficient of max(cos, 0)) = 2 pi int_0^1 t P_l(t) dt
        ref = 2 * math.pi * quad(lambda t: t * eval_legendre(l, t), 0.0, 1.0, epsabs=1e-14)[0]
        assert float(a[l]) == pytest.approx(ref, abs=1e-12), l
    # the kernel route: zonal SH coefficients of max(t, 0), then the sqrt(4 pi / (2l + 1)) factor
    k = sh.zonal_kernel_coeffs(lambda t: t, 13, n=32, interval=(0.0, 1.0))
    lam = sh.convolve_zonal(torch.ones(169, dtype=F64), k, kind="sh")
    torch.testing.assert_close(lam[[l * l + l for l in range(13)]], a, atol=1e-13, rtol=0)
    # a Phong-like lobe cos^N over the whole sphere's support [0, 1]: Lambda_0 = 2 pi / (N + 1)
    kn = sh.zonal_kernel_coeffs(lambda t: t ** 10, 3, n=32, interval=(0.0, 1.0))
    assert float(sh.convolve_zonal(torch.ones(9, dtype=F64), kn, kind="sh")[0]) == pytest.approx(2 * math.pi / 11)


def test_constant_environment_gives_pi_L():
    L = torch.tensor([0.3, 1.0, 2.5], dtype=F64)
    coeffs = torch.zeros(9, 3, dtype=F64)
    coeffs[0] = L * math.sqrt(4 * math.pi)                             # L = c_00 Y_00
    n = _random_dirs(20, seed=4)
    torch.testing.assert_close(sh.irradiance_from_sh(coeffs, n), (math.pi * L).expand(20, 3))


def test_linear_environment_gives_closed_form():
    """L(w) = a + b w_y: E(n) = pi a + (2 pi / 3) b n_y (integrate over the hemisphere about n)."""
    a, b = 1.5, 0.7
    dirs, w = sh.sphere_quadrature(6)
    coeffs = sh.sh_project(lambda d: (a + b * d[:, 1])[:, None].expand(-1, 3), dirs, w, 3)
    n = _random_dirs(30, seed=5)
    expected = (math.pi * a + 2 * math.pi / 3 * b * n[:, 1])[:, None].expand(-1, 3)
    torch.testing.assert_close(sh.irradiance_from_sh(coeffs, n), expected, atol=1e-12, rtol=0)


def test_irradiance_against_direct_integration():
    """A random 3-band environment: sum A^_l L_lm Y_lm is the exact irradiance (band-limited input)."""
    g = torch.Generator().manual_seed(6)
    c = torch.randn(9, 1, generator=g, dtype=F64)
    n = _random_dirs(5, seed=7)
    dirs, w = sh.sphere_quadrature(400, 800)
    L = sh.sh_eval(dirs, 3) @ c
    cos = (n @ dirs.T).clamp(min=0.0)                                  # [5, K]
    direct = cos @ (w[:, None] * L)
    torch.testing.assert_close(sh.irradiance_from_sh(c, n), direct, atol=2e-4, rtol=0)


def test_rotation_matches_projection_of_rotated_function():
    g = torch.Generator().manual_seed(8)
    c = torch.randn(25, 2, generator=g, dtype=F64)                      # 5 bands
    dirs, w = sh.sphere_quadrature(6, 12)
    for seed in range(5):
        R = _random_rotation(100 + seed)
        rotated = lambda d: sh.sh_eval(d @ R, 5) @ c                    # noqa: E731  f(R^-1 d)
        expected = sh.sh_project(rotated, dirs, w, 5)
        got = sh.rotate(c, R)
        torch.testing.assert_close(got, expected, atol=1e-12, rtol=0)
        for l in range(5):                                              # band energy is invariant
            s = slice(l * l, (l + 1) ** 2)
            torch.testing.assert_close(got[s].pow(2).sum(0), c[s].pow(2).sum(0))


def test_rotation_matrix_structure():
    R1, R2 = _random_rotation(1), _random_rotation(2)
    M1, M2 = sh.sh_rotation(R1, 6), sh.sh_rotation(R2, 6)
    torch.testing.assert_close(M1 @ M1.T, torch.eye(36, dtype=F64), atol=1e-12, rtol=0)
    torch.testing.assert_close(sh.sh_rotation(R1 @ R2, 6), M1 @ M2, atol=1e-12, rtol=0)
    torch.testing.assert_close(sh.sh_rotation(torch.eye(3, dtype=F64), 6), torch.eye(36, dtype=F64),
                               atol=1e-12, rtol=0)
    # band 1 rotates like the vector (x, y, z) itself
    torch.testing.assert_close(M1[1:4, 1:4], R1, atol=1e-12, rtol=0)
    # batched rotations
    torch.testing.assert_close(sh.sh_rotation(torch.stack([R1, R2]), 6), torch.stack([M1, M2]))


def test_float32_eval_agrees_with_float64():
    d = _random_dirs(1000, seed=9)
    y64 = sh.sh_eval(d, 12)
    y32 = sh.sh_eval(d.float(), 12)
    assert y32.dtype == torch.float32
    assert (y32.double() - y64).abs().max() < 1e-4
