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


def test_batched_rotation_blocks_equal_sh_rotation():
    """Ivanic-Ruedenberg's recurrence (sh_rotation_blocks) against the quadrature (sh_rotation): 40
    random proper rotations, the identity and axis swaps, up to 9 bands, float64 to 1e-12 (measured
    6e-15 at 8 bands) and float32 to 1e-5; a batch [2, 20, 3, 3] keeps its shape."""
    rots = torch.stack([_random_rotation(200 + s) for s in range(40)]
                       + [torch.eye(3, dtype=F64), torch.tensor([[0., 1, 0], [0, 0, 1], [1, 0, 0]], dtype=F64),
                          torch.tensor([[-1., 0, 0], [0, -1, 0], [0, 0, 1]], dtype=F64)])
    for bands in (1, 2, 3, 5, 9):
        full = sh.sh_rotation(rots, bands)
        blocks = sh.sh_rotation_blocks(rots, bands)
        assert len(blocks) == bands
        for l, blk in enumerate(blocks):
            s = slice(l * l, (l + 1) ** 2)
            assert blk.shape == (rots.shape[0], 2 * l + 1, 2 * l + 1)
            torch.testing.assert_close(blk, full[:, s, s], atol=1e-12, rtol=0)
            torch.testing.assert_close(sh.sh_rotation_blocks(rots.float(), bands)[l].double(), full[:, s, s],
                                       atol=1e-5, rtol=0)
    shaped = sh.sh_rotation_blocks(rots[:40].reshape(2, 20, 3, 3), 4)
    torch.testing.assert_close(shaped[3].reshape(40, 7, 7), sh.sh_rotation_blocks(rots[:40], 4)[3])


@pytest.mark.parametrize("bands", [1, 2, 3, 4, 5])
def test_rotation_matrices_are_orthogonal_up_to_band_five(bands):
    """Proper and improper rotations alike: M M^T = I, det M = +-1 per block, no entry across bands."""
    n = bands * bands
    band = sh.band_of_index(bands)
    for seed in range(4):
        R = _random_rotation(200 + seed)
        for Q in (R, -R):                                               # -R is improper
            M = sh.sh_rotation(Q, bands)
            torch.testing.assert_close(M @ M.T, torch.eye(n, dtype=F64), atol=1e-12, rtol=0)
            assert (M[band[:, None] != band[None, :]] == 0).all()
    torch.testing.assert_close(sh.sh_rotation(torch.eye(3, dtype=F64), bands), torch.eye(n, dtype=F64),
                               atol=1e-12, rtol=0)


def test_rotating_coefficients_equals_reprojecting_at_sixteen_rotations():
    """16 random rotations, 4 bands, 3 channels: rotate(c, R) = the quadrature projection of f(R^-1 d)
    (exact quadrature: degree 3 + 3 < 2 * 5), and the batched matrices agree with the single ones."""
    g = torch.Generator().manual_seed(11)
    c = torch.randn(16, 3, generator=g, dtype=F64)
    dirs, w = sh.sphere_quadrature(5, 10)
    Rs = torch.stack([_random_rotation(300 + k) for k in range(16)])
    Ms = sh.sh_rotation(Rs, 4)
    for k in range(16):
        R = Rs[k]
        expected = sh.sh_project(lambda d, R=R: sh.sh_eval(d @ R, 4) @ c, dirs, w, 4)
        torch.testing.assert_close(sh.rotate(c, R), expected, atol=1e-12, rtol=0)
        torch.testing.assert_close(Ms[k] @ c, expected, atol=1e-12, rtol=0)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 90.0, 137.0, -75.0])
def test_rotation_about_the_polar_axis_has_its_closed_form(angle_deg):
    """A turn by a about world +Y (the polar axis; rotation_y, right-handed) shifts the azimuth
    phi = atan2(x, z) by a, so band l's (m, -m) pair mixes as
    c'_m = cos(m a) c_m - sin(m a) c_-m, c'_-m = sin(m a) c_m + cos(m a) c_-m, and m = 0 stays."""
    from shadelab.lighting.latlong import rotation_y

    bands = 6
    M = sh.sh_rotation(rotation_y(angle_deg), bands)
    a = math.radians(angle_deg)
    expected = torch.zeros(bands * bands, bands * bands, dtype=F64)
    for l in range(bands):
        expected[l * l + l, l * l + l] = 1.0
        for m in range(1, l + 1):
            p, q = l * l + l + m, l * l + l - m
            expected[p, p] = expected[q, q] = math.cos(m * a)
            expected[p, q] = -math.sin(m * a)
            expected[q, p] = math.sin(m * a)
    torch.testing.assert_close(M, expected, atol=1e-12, rtol=0)
    # and the rotated function is the original at the turned-back direction
    g = torch.Generator().manual_seed(12)
    c = torch.randn(bands * bands, generator=g, dtype=F64)
    d = _random_dirs(50, seed=13)
    R = rotation_y(angle_deg)
    torch.testing.assert_close(sh.sh_eval(d, bands) @ (M @ c), sh.sh_eval(d @ R, bands) @ c, atol=1e-12, rtol=0)


def test_band_one_of_the_rotation_is_the_rotation_itself():
    """In the basis order Y_1,-1 = c x, Y_1,0 = c y, Y_1,1 = c z the 3x3 block is R, batched too."""
    Rs = torch.stack([_random_rotation(400 + k) for k in range(8)])
    torch.testing.assert_close(sh.sh_rotation(Rs, 3)[:, 1:4, 1:4], Rs, atol=1e-12, rtol=0)


def test_cosine_lobe_zonal_coefficients():
    """k_l of max(t, 0) (zonal_kernel_coeffs) for l = 0..4 are A^_l sqrt((2l + 1) / 4 pi), in closed
    form sqrt(pi)/2, sqrt(pi/3), sqrt(5 pi)/8, 0, -sqrt(pi)/16 (to 1e-12). The task's listed values
    0.8862268925, 1.0233267546, 0.4954159260, 0, -0.1107783690 agree only to 5e-8 (they are not the
    closed forms' digits: sqrt(pi/3) = 1.0233267080), so they are checked to 1e-7."""
    k = sh.zonal_kernel_coeffs(lambda t: t.clamp(min=0.0), 5, n=64, interval=(0.0, 1.0))
    rp = math.sqrt(math.pi)
    closed = torch.tensor([rp / 2, math.sqrt(math.pi / 3), math.sqrt(5 * math.pi) / 8, 0.0, -rp / 16], dtype=F64)
    torch.testing.assert_close(k, closed, atol=1e-12, rtol=0)
    listed = torch.tensor([0.8862268925, 1.0233267546, 0.4954159260, 0.0, -0.1107783690], dtype=F64)
    torch.testing.assert_close(k, listed, atol=1e-7, rtol=0)
    a = sh.zonal_convolution_coeffs(5)
    torch.testing.assert_close(k, a * torch.sqrt((2 * torch.arange(5, dtype=F64) + 1) / (4 * math.pi)),
                               atol=1e-12, rtol=0)


@pytest.mark.parametrize("direction", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-0.3, 0.5, -0.8], [0.6, -0.7, 0.2]])
def test_a_projected_lobe_peaks_where_it_points(direction):
    """A narrow lobe max(d.s, 0)^40 at s, projected (6 bands) by quadrature, reconstructs with its
    maximum at s (within the 2-degree search grid) and its minimum opposite: a sign or axis-order error
    in the basis would move the peak to a mirrored or permuted direction."""
    s = torch.tensor(direction, dtype=F64)
    s = s / s.norm()
    dirs, w = sh.sphere_quadrature(64)
    c = sh.sh_project(lambda d: (d @ s).clamp(min=0.0) ** 40, dirs, w, 6)
    grid, _ = sh.sphere_quadrature(90, 180)
    f = sh.sh_reconstruct(c, grid)
    peak = grid[int(torch.argmax(f))]
    assert float(peak @ s) > math.cos(math.radians(3.0)), (peak, s)
    # the same through band 1 alone: its vector part is (c_1,-1, c_1,0, c_1,1) proportional to s
    v = c[1:4] / c[1:4].norm()
    torch.testing.assert_close(v, s, atol=1e-6, rtol=0)


# ------------------------------------------------- the zxzxz rotation and the coefficient-major evaluation

def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=F64)


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], dtype=F64)


def _rotations_with_poles():
    """40 random proper rotations, the identity, axis swaps and frames whose Euler angle beta is 0, pi or
    within 1e-9 of them (the ground plane's frames: the normal is the SH pole)."""
    near = [_rot_y(0.3) @ _rot_x(b) @ _rot_y(1.1) for b in (0.0, 1e-12, 1e-9, 1e-6, 1e-3, math.pi - 1e-9,
                                                               math.pi, 0.5 * math.pi)]
    swaps = [torch.tensor([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=F64),
             torch.tensor([[-1.0, 0, 0], [0, -1, 0], [0, 0, 1]], dtype=F64),
             torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=F64)]
    return torch.stack([_random_rotation(500 + s) for s in range(40)] + [torch.eye(3, dtype=F64)] + swaps + near)


def test_pair_order_is_a_permutation_within_each_band():
    for bands in (1, 2, 5, 9):
        perm = sh.pair_order(bands)
        assert sorted(perm.tolist()) == list(range(bands * bands))
        band = sh.band_of_index(bands)
        torch.testing.assert_close(band[perm], band)                    # every band keeps its place
        for l in range(1, bands):                                       # m = 0, 1 .. l, -1 .. -l
            m = perm[l * l:(l + 1) ** 2] - l * (l + 1)
            assert m.tolist() == [0] + list(range(1, l + 1)) + [-k for k in range(1, l + 1)]


def test_euler_angles_rebuild_the_rotation_at_the_poles_too():
    """R = Ry(alpha) Rx(beta) Ry(gamma) from euler_trig's (cos, sin) of the three angles, float64 to 1e-14
    for every rotation, pole-aligned ones included (beta = 0, pi, 1e-12 from them), and the multiples
    m = 2 .. 7 are cos / sin of m times the angle."""
    rots = _rotations_with_poles()
    ca, sa, cb, sb, cc, sc = sh.euler_trig(rots, 8)
    assert ca.shape == (7, rots.shape[0])
    a, b, g = torch.atan2(sa[0], ca[0]), torch.atan2(sb[0], cb[0]), torch.atan2(sc[0], cc[0])
    rebuilt = torch.stack([_rot_y(float(a[k])) @ _rot_x(float(b[k])) @ _rot_y(float(g[k])) for k in range(len(a))])
    torch.testing.assert_close(rebuilt, rots, atol=1e-14, rtol=0)
    assert (sb[0] >= 0).all()                                           # beta in [0, pi]
    m = torch.arange(1, 8, dtype=F64)[:, None]
    torch.testing.assert_close(ca, torch.cos(m * a), atol=1e-13, rtol=0)
    torch.testing.assert_close(sc, torch.sin(m * g), atol=1e-13, rtol=0)


@pytest.mark.parametrize("bands", [1, 2, 3, 5, 8])
def test_zxzxz_rotation_equals_sh_rotation(bands):
    """rotate_pairs (any coefficient vectors) and rotate_shared (one vector for every rotation) against
    sh_rotation's exact quadrature matrices: float64 to 1e-12 (measured 2e-14 at 8 bands), pole-aligned
    frames included; float32 no worse than twice Ivanic-Ruedenberg's float32 blocks (both about 6e-7 on
    unit-variance coefficients at 5 bands, angles computed in float64 either way)."""
    rots = _rotations_with_poles()
    n, k = rots.shape[0], bands * bands
    full = sh.sh_rotation(rots, bands)                                  # [n, k, k]
    perm, inv = sh.pair_order(bands), torch.argsort(sh.pair_order(bands))
    g = torch.Generator().manual_seed(21)
    x = torch.randn(n, k, 3, generator=g, dtype=F64)                    # one vector per rotation
    light = torch.randn(k, 3, generator=g, dtype=F64)
    expected = torch.einsum("nij,njc->nic", full, x)
    expected_shared = torch.einsum("nij,jc->nic", full, light)

    def pairs_in(t):                                                    # [n, k, 3] -> [k, 3, n] pair layout
        return t[:, perm].permute(1, 2, 0).contiguous()

    def pairs_out(t):                                                   # [k, 3, n] pair layout -> [n, k, 3]
        return t[inv].permute(2, 0, 1)

    got = pairs_out(sh.rotate_pairs(sh.euler_trig(rots, bands), pairs_in(x), bands))
    torch.testing.assert_close(got, expected, atol=1e-12, rtol=0)
    shared = pairs_out(sh.rotate_shared(sh.euler_trig(rots, bands), light, bands))
    torch.testing.assert_close(shared, expected_shared, atol=1e-12, rtol=0)
    # float32
    got32 = pairs_out(sh.rotate_pairs(sh.euler_trig(rots.float(), bands), pairs_in(x.float()), bands))
    blocks32 = sh.sh_rotation_blocks(rots.float(), bands)
    old32 = torch.cat([blk @ x.float()[:, l * l:(l + 1) ** 2] for l, blk in enumerate(blocks32)], dim=1)
    err, err_old = (got32.double() - expected).abs().max(), (old32.double() - expected).abs().max()
    assert got32.dtype == torch.float32 and err <= 2 * err_old + 1e-7


def test_sh_eval_rows_equals_sh_eval():
    """The coefficient-major evaluation (row recurrences, shrm's 18 bands) against sh_eval: float64 to
    1e-13 up to 24 bands (poles included), the pair layout the same values permuted, float32 within
    the float32 sh_eval's own error of float64 (about 2e-5 at 18 bands), and a preallocated out filled."""
    d = torch.cat([_random_dirs(400, seed=22), torch.tensor([[0.0, 1, 0], [0, -1, 0], [1, 0, 0]], dtype=F64)])
    for bands in (1, 2, 3, 5, 18, 24):
        ref = sh.sh_eval(d, bands)
        torch.testing.assert_close(sh.sh_eval_rows(d, bands), ref.T, atol=1e-13, rtol=0)
        torch.testing.assert_close(sh.sh_eval_rows(d, bands, pairs=True), ref[:, sh.pair_order(bands)].T,
                                   atol=1e-13, rtol=0)
    ref = sh.sh_eval(d, 18)
    err32 = (sh.sh_eval_rows(d.float(), 18).double() - ref.T).abs().max()
    err_old = (sh.sh_eval(d.float(), 18).double() - ref).abs().max()
    assert err32 <= 2 * err_old
    out = torch.full((81, d.shape[0]), float("nan"), dtype=F64)
    assert sh.sh_eval_rows(d, 9, out=out) is out and torch.isfinite(out).all()
