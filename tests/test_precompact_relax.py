"""The relaxation's stopping rule (:func:`fem_app.precompact.protocol.relax`): creep is not rest.

A relaxation ends free, balanced, at rest or at the step cap. "At rest" extrapolates the
largest surface displacement over successive windows geometrically,
``D_k r / (1 - r)`` with ``r`` the larger of the last two ratios ``D_k / D_(k-1)``, and accepts the state when that bound on
the motion still to come is below half the noise overlap ``load_threshold d``.

- A block creeping down an incline steeper than the Coulomb angle at its viscous terminal
  speed moves by less than the rest limit per window, so a per-window displacement
  threshold would call it rest; the rule does not (steady motion, r = 1), and the
  relaxation ends at the cap.
- A sphere lightly pressed onto the bottom, overdamped, approaches its equilibrium
  exponentially: the unbalanced force stays above the tolerance for many windows, but the
  rule calls it at rest after three windows, and the contact force is then within the
  stated bound of its equilibrium value m g.
"""

import math

import numpy as np

from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact.engine import LawParams, make_state, update_derived
from fem_app.precompact.protocol import relax, remaining_motion, surface_displacement

BIG = [10.0, 10.0, 10.0]
R = 0.05
D = 2 * R  # the mean diameter of a one-sphere bed: the pressure scale is k_n / d
KN = 1.0e4


def _law(mu, gravity, zeta_b, dt):
    return LawParams(kn=KN, kt=0.5 * KN, zeta=0.0, mu=mu, wall_mu=(mu,) * 6, mu_roll=0.0, dt=dt, damping=0.0,
                     viscous=zeta_b, gravity=gravity)


def test_remaining_motion_is_the_geometric_tail():
    assert remaining_motion([2.0, 1.0, 0.5]) == 0.5  # r = 1/2: 1/4 + 1/8 + ... = 1/2
    assert remaining_motion([8.0, 2.0, 1.0]) == 1.0  # the slower of the two ratios (1/2), not 1/4
    assert remaining_motion([2.0, 1.0, 1.0]) == math.inf  # a transient decaying into a steady creep
    assert remaining_motion([1.0, 1.0, 1.0]) == math.inf  # steady: no bound
    assert remaining_motion([1.0, 2.0, 1.5]) == math.inf
    assert remaining_motion([2.0, 1.0]) == math.inf  # two windows are not enough
    assert remaining_motion([2.0, 1.0, 0.0]) == 0.0
    assert remaining_motion([100.0, 10.0, 1.0]) == 1.0  # never below what the last window moved


def test_surface_displacement_counts_rotation_by_the_largest_semi_axis():
    x0 = np.zeros((2, 3))
    q0 = np.array([[1.0, 0, 0, 0]] * 2)
    angle = 1e-7  # small: exact from the quaternion's vector part
    q = q0.copy()
    q[1] = [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
    x = x0.copy()
    x[0, 0] = 1e-8
    amax = np.array([0.1, 0.3])
    assert math.isclose(surface_displacement(x, q, x0, q0, amax), 0.3 * angle, rel_tol=1e-9)


def _block_on_incline(tan_theta, mu):
    """A non-rotating sphere on the bottom wall, gravity tilted by theta, at its static overlap, the
    tangential spring preloaded to the static force (capped at mu f_n)."""
    theta = math.atan(tan_theta)
    s = make_state([[5.0, 5.0, R]], [[1, 0, 0, 0]], [R, R, R], BIG, density=1000.0)
    s.inertia_factor = 1e9
    update_derived(s)
    m = s.mass[0]
    s.x[0, 2] = R - m * math.cos(theta) / KN
    s.whist[0, 2, 0] = -m * min(math.sin(theta), mu * math.cos(theta)) / (0.5 * KN)
    return s, (math.sin(theta), 0.0, -math.cos(theta)), m


def test_creep_at_the_coulomb_limit_is_not_rest():
    mu = 0.5
    s, g, m = _block_on_incline(mu + 0.02, mu)  # unbalanced force / contact force = tan - mu = 0.02 > 1e-2
    dt = 0.05 * math.sqrt(m / KN)
    zeta_b = 5.0  # viscous: terminal speed g (sin - mu cos) / gamma, a slow creep (gamma dt = 0.5)
    p = _law(mu, g, zeta_b, dt)
    gamma = 2 * zeta_b * math.sqrt(KN / m)
    v_t = (g[0] - mu * -g[2]) / gamma
    probe = PrecompactConfig()
    rest_limit = 0.5 * probe.rest_tolerance * probe.load_threshold * D
    window = 25 * max(1, int(0.5 * rest_limit / (v_t * dt) / 25))  # creeps by about half the limit per window
    cfg = PrecompactConfig(minimiser="damped", max_relax_steps=12000, rest_window=window, relax_tolerance=1e-2)
    per_window = v_t * window * dt
    assert 0.1 * rest_limit < per_window < rest_limit  # a per-window threshold would be fooled
    x0 = s.x[0, 0]
    steps, end, _ = relax(s, p, cfg, KN / D)
    assert end == "cap" and steps == cfg.max_relax_steps
    moved = s.x[0, 0] - x0
    # it crept at the terminal speed all along (after a transient of one viscous time 1 / gamma)
    assert math.isclose(moved, v_t * (steps * dt - 1 / gamma), rel_tol=0.05)
    assert moved > 5 * rest_limit  # more than the rest test allows over the whole relaxation


def test_block_below_the_coulomb_angle_stays_and_is_relaxed():
    mu = 0.5
    s, g, m = _block_on_incline(mu - 0.1, mu)
    s.whist[0, 2, 0] = -m * g[0] / (0.5 * KN)  # tangential spring preloaded to the static force
    dt = 0.05 * math.sqrt(m / KN)
    cfg = PrecompactConfig(minimiser="damped", max_relax_steps=12000)
    steps, end, _ = relax(s, _law(mu, g, 1.0, dt), cfg, KN / D)
    assert end in ("balanced", "rest") and steps < cfg.max_relax_steps


def test_overdamped_approach_to_rest_is_relaxed_before_it_is_balanced():
    s = make_state([[5.0, 5.0, R]], [[1, 0, 0, 0]], [R, R, R], BIG, density=1000.0)
    m = s.mass[0]
    f = 0.01  # time step factor: dt = f sqrt(m / k_n)
    zeta_b = 25.0  # overdamped, gamma dt = 2 zeta_b f = 0.5 (stable): the excess overlap decays by
    window = 1250  # exp(-f / (2 zeta_b)) per step, exp(-0.25) per window
    cfg = PrecompactConfig(minimiser="damped", max_relax_steps=30000, rest_window=window)
    f_noise = cfg.load_threshold * KN * D
    g_z = 3.0 * f_noise / m  # equilibrium force m g = 3 x the noise force: loaded, not free
    delta_eq = m * g_z / KN
    s.x[0, 2] = R - 1.1 * delta_eq  # 10 % over-pressed: unbalanced force / contact force ~ 0.1
    p = _law(0.0, (0.0, 0.0, -g_z), zeta_b, f * math.sqrt(m / KN))
    steps, end, _ = relax(s, p, cfg, KN / D)
    # the unbalanced ratio takes ~9 windows to fall from 0.1 to 1e-2; the rest test needs three
    assert end == "rest" and steps <= 4 * window
    fn = s.fn_wall[0, 2]
    assert abs(fn - m * g_z) < 0.5 * cfg.rest_tolerance * f_noise  # the stated bound on what is still to come
    assert abs(fn - m * g_z) / fn > cfg.relax_tolerance  # and the balance test had not passed
