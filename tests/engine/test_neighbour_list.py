"""The neighbour list against brute force, and periodic boundaries against explicit images."""

import numpy as np
import pytest
from numba import njit

import graindrag as gd
from graindrag.cpu.neighbour_list import NeighbourList
from graindrag.kernels import neighbours as KN
from graindrag.kernels.contact import contact_law, eta_normal
from helpers import D, R, poured_bed


def listed_pairs(sim):
    a, b = sim.listed_pairs()
    return {(min(p, q), max(p, q)) for p, q in zip(a.tolist(), b.tolist())}


def random_state(rng, n, box, with_intruder, intruder_radius=2.5 * D):
    pos = np.column_stack(
        [
            rng.uniform(0, box.length_x_m, n),
            rng.uniform(0, 6 * D, n),
            rng.uniform(0, box.length_z_m, n),
        ]
    )
    radius = np.full(n, R)
    driven = np.zeros(n, bool)
    if with_intruder:
        radius[0], driven[0] = intruder_radius, True
        pos[0] = [0.3 * D, 3 * D, box.length_z_m - 0.2 * D]  # straddles both periodic edges
    return gd.State.spheres(pos, radius, [gd.thesis_grain()], driven=driven)


@pytest.mark.parametrize("with_intruder", [False, True])
@pytest.mark.parametrize("width_d", [3, 7])  # 3 d: fewer than 3 cells across
def test_neighbour_list_equals_brute_force_pairs(with_intruder, width_d):
    """Grains alone: the narrow direction is z; with a large body (not binned, it scans
    the cells it overlaps) the narrow one is x, and at 3 d the body is 1.6 d across (a
    5 d body needs a box of 6.2 d), so that both the narrow grid and the large body's
    scan over a grid of 2 cells, each cell met from both sides, are exercised."""
    rng = np.random.default_rng(width_d)
    if with_intruder:
        box = gd.Box(length_x_m=width_d * D, length_z_m=7 * D)
        st = random_state(rng, 300 * width_d // 7, box, True, 2.5 * D if width_d >= 7 else 0.8 * D)
    else:
        box = gd.Box(length_x_m=7 * D, length_z_m=width_d * D)
        st = random_state(rng, 300, box, False)
    sim = gd.Simulation(
        st,
        box,
        [gd.thesis_grain()],
        1e-5,
        gravity_m_per_s2=(0, 0, 0),
        max_overlap_fraction=1.0,
        large_radius_factor=1.5,
    )
    _, cx, _, cz, ncx, _, ncz = sim.engine.neighbours.grid(sim.engine.x)
    assert (ncx if with_intruder else ncz) == (2 if width_d == 3 else 6)
    assert sim.engine.large[sim.engine.index_of()[0]] == with_intruder
    x = sim.position_m
    ref = set(KN.brute_force_pairs(x, st.radius_m, box.length_x_m, box.length_z_m, sim.skin))
    assert len(ref) > 100
    assert listed_pairs(sim) == ref
    assert sum(np.diff(sim.engine.neighbours.row_ptr)) == len(ref)  # each pair listed once


def _pairs_within(x, radius, lx, lz, reach):
    """Every pair (i < j) with |x_i - x_j| < r_i + r_j + reach, the x and z separations
    taken to their minimum image: the O(N^2) reference, vectorised (independent of
    ``kernels.neighbours``)."""
    d = x[:, None, :] - x[None, :, :]
    d[..., 0] -= lx * np.round(d[..., 0] / lx)
    d[..., 2] -= lz * np.round(d[..., 2] / lz)
    cut = radius[:, None] + radius[None, :] + reach
    i, j = np.nonzero(np.triu(np.einsum("ijk,ijk->ij", d, d) < cut * cut, 1))
    return set(zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("r_max", [1.0, 2.0], ids=["0.5-1 R", "0.5-2 R"])
def test_neighbour_list_of_a_size_distribution_and_an_intruder_holds_every_pair_as_it_moves(r_max):
    """Grain radii spread over the factor 2 the engine bins as grains (0.5 R to R, both
    ends present: R = 2 r_min is still a grain, ``large_radius_factor``), or over a factor
    4 (0.5 R to 2 R: the grains above 2 r_min go the large bodies' way, each its own row
    against the bins and the other large ones), and a driven
    5 d intruder straddling both periodic edges and moving across them, in a periodic box;
    the grains overlap slightly at first and move at ~0.3 m/s.  Right after each build
    the list is every pair within r_i + r_j + skin of brute force (minimum image); at every
    step between builds it holds every touching pair, and every pair within
    r_i + r_j + skin - 2 (the largest displacement since the build)."""
    rng = np.random.default_rng(11)
    box = gd.Box(length_x_m=8 * D, length_z_m=7 * D)
    lx, lz = box.length_x_m, box.length_z_m
    big = 2.5 * D
    pos = [np.array([lx - 0.5 * D, 3.0 * D, lz - 0.2 * D])]
    radius = [big]
    sizes = np.concatenate([[0.5 * R, r_max * R], rng.uniform(0.5 * R, r_max * R, 3000)])
    n_bodies = 501 if r_max == 1.0 else 281  # what the box holds loosely
    for r in sizes:  # random sequential placement, overlaps of up to 2 % allowed
        for _ in range(20):
            p = np.array([rng.uniform(0, lx), rng.uniform(r, 6 * D), rng.uniform(0, lz)])
            d = np.array(pos) - p
            d[:, 0] -= lx * np.round(d[:, 0] / lx)
            d[:, 2] -= lz * np.round(d[:, 2] / lz)
            if np.all(np.linalg.norm(d, axis=1) >= 0.98 * (np.array(radius) + r)):
                pos.append(p)
                radius.append(r)
                break
        if len(pos) == n_bodies:
            break
    pos, radius = np.array(pos), np.array(radius)
    assert len(pos) == n_bodies and radius[1] == 0.5 * R and radius[2] == r_max * R
    driven = np.zeros(len(pos), bool)
    driven[0] = True
    vel = rng.normal(0, 0.3, pos.shape)
    vel[0] = [1.0, 0.0, 0.6]
    mat = gd.thesis_grain()
    st = gd.State.spheres(pos, radius, [mat], velocity_m_per_s=vel, driven=driven)
    # dt resolves the smallest grains' contact (17 steps); the skin is 0.1 d
    sim = gd.Simulation(
        st, box, [mat], 2.5e-6, gravity_m_per_s2=(0, 0, 0), skin_m=0.1 * D, max_overlap_fraction=1.0
    )
    large = sim.engine.large[sim.engine.index_of()]  # by id
    assert large[0]
    # the grains up to R = 2 r_min binned, the larger ones (0.5-2 R) large bodies
    np.testing.assert_array_equal(large[1:], radius[1:] > 2 * 0.5 * R)
    assert r_max == 1.0 or large.sum() > 30  # 48 here
    skin = sim.skin
    builds, x_built, checked = -1, None, 0
    for _ in range(400):
        x = sim.position_m
        listed = listed_pairs(sim)
        if sim.n_builds != builds:  # a fresh list: exactly brute force's
            builds, x_built = sim.n_builds, x.copy()
            ref = _pairs_within(x, radius, lx, lz, skin)
            assert listed == ref, (sorted(ref - listed)[:5], sorted(listed - ref)[:5])
            assert sum(np.diff(sim.engine.neighbours.row_ptr)) == len(ref)
            assert any(0 in p for p in ref) and len(ref) > 300
            checked += 1
        else:
            moved = x - x_built
            moved[:, 0] -= lx * np.round(moved[:, 0] / lx)
            moved[:, 2] -= lz * np.round(moved[:, 2] / lz)
            dmax = float(np.sqrt(np.einsum("ij,ij->i", moved, moved).max()))
            assert dmax <= 0.5 * skin
            must = _pairs_within(x, radius, lx, lz, skin - 2 * dmax)
            assert must <= listed, sorted(must - listed)[:5]
        touching = _pairs_within(x, radius, lx, lz, 0.0)
        assert touching <= listed, sorted(touching - listed)[:5]
        sim.step()
    assert checked > 10  # many builds, the intruder across both edges
    assert np.abs(sim.unwrapped_position_m[0] - pos[0])[[0, 2]].min() > 0.2 * D


@pytest.mark.parametrize("guess", [0, 1, 64])
def test_neighbour_list_built_from_a_wrong_row_estimate_is_still_complete(monkeypatch, guess):
    """The list is built in one scan into room sized by an estimate (the first build: a
    guessed number of partners a row); a room too small is scanned again with twice the
    slack, a room too large only costs memory: the pairs equal brute force either way."""
    monkeypatch.setattr(NeighbourList, "FIRST_ROW_GUESS", guess)
    rng = np.random.default_rng(5)
    box = gd.Box(length_x_m=7 * D, length_z_m=7 * D)
    st = random_state(rng, 400, box, True)
    sim = gd.Simulation(
        st, box, [gd.thesis_grain()], 1e-5, gravity_m_per_s2=(0, 0, 0), max_overlap_fraction=1.0
    )
    ref = set(
        KN.brute_force_pairs(sim.position_m, st.radius_m, box.length_x_m, box.length_z_m, sim.skin)
    )
    assert listed_pairs(sim) == ref and sum(np.diff(sim.engine.neighbours.row_ptr)) == len(ref)


@njit(cache=True)
def _brute_force_forces(
    x,
    v,
    w,
    radius,
    inv_mass,
    mass,
    lx,
    lz,
    kn,
    kt,
    zeta,
    xt,
    mu,
    hist,
    floor_hist,
    dt,
    update,
    gy,
    f,
    t,
):
    """O(N^2) reference: every pair tested every step, history in an N x N table."""
    n = x.shape[0]
    f[:] = 0.0
    t[:] = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[i, 0] - x[j, 0]
            dx -= lx * np.round(dx / lx)
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            dz -= lz * np.round(dz / lz)
            rsq = dx * dx + dy * dy + dz * dz
            rs = radius[i] + radius[j]
            if rsq >= rs * rs:
                hist[i, j, :] = 0.0
                continue
            out = contact_law(
                dx,
                dy,
                dz,
                rsq,
                rs,
                v[i, 0] - v[j, 0],
                v[i, 1] - v[j, 1],
                v[i, 2] - v[j, 2],
                radius[i] * w[i, 0] + radius[j] * w[j, 0],
                radius[i] * w[i, 1] + radius[j] * w[j, 1],
                radius[i] * w[i, 2] + radius[j] * w[j, 2],
                mass[i] * mass[j] / (mass[i] + mass[j]),
                kn,
                kt,
                eta_normal(zeta, kn, mass[i] * mass[j] / (mass[i] + mass[j])),
                xt,
                mu,
                False,
                hist[i, j, 0],
                hist[i, j, 1],
                hist[i, j, 2],
                dt,
                update,
            )
            for d in range(3):
                f[i, d] += out[d]
                f[j, d] -= out[d]
                t[i, d] -= radius[i] * out[3 + d]
                t[j, d] -= radius[j] * out[3 + d]
                hist[i, j, d] = out[6 + d]
    for i in range(n):
        if inv_mass[i] == 0.0:
            continue
        y = x[i, 1]
        if y < radius[i]:
            out = contact_law(
                0.0,
                y,
                0.0,
                y * y,
                radius[i],
                v[i, 0],
                v[i, 1],
                v[i, 2],
                radius[i] * w[i, 0],
                radius[i] * w[i, 1],
                radius[i] * w[i, 2],
                mass[i],
                kn,
                kt,
                eta_normal(zeta, kn, mass[i]),
                xt,
                mu,
                False,
                floor_hist[i, 0],
                floor_hist[i, 1],
                floor_hist[i, 2],
                dt,
                update,
            )
            for d in range(3):
                f[i, d] += out[d]
                t[i, d] -= radius[i] * out[3 + d]
                floor_hist[i, d] = out[6 + d]
        else:
            floor_hist[i, :] = 0.0
        f[i, 1] += gy / inv_mass[i]


def brute_force_trajectory(st, box, mat, dt, n_steps):
    x, v, w = st.position_m.copy(), st.velocity_m_per_s.copy(), st.omega_rad_per_s.copy()
    inv_m = np.where(st.driven, 0.0, 1.0 / st.mass_kg)
    inv_i = np.where(st.driven, 0.0, 1.0 / st.inertia_kg_m2)
    n = st.n
    hist, fh = np.zeros((n, n, 3)), np.zeros((n, 3))
    f, t = np.zeros((n, 3)), np.zeros((n, 3))
    tab = gd.ContactTable([mat])
    p = [float(a[0, 0]) for a in tab.arrays()]
    args = (box.length_x_m, box.length_z_m, *p)
    _brute_force_forces(
        x, v, w, st.radius_m, inv_m, st.mass_kg, *args, hist, fh, dt, False, -9.81, f, t
    )
    for _ in range(n_steps):
        v += 0.5 * dt * f * inv_m[:, None]
        w += 0.5 * dt * t * inv_i[:, None]
        x += dt * v
        _brute_force_forces(
            x, v, w, st.radius_m, inv_m, st.mass_kg, *args, hist, fh, dt, True, -9.81, f, t
        )
        v += 0.5 * dt * f * inv_m[:, None]
        w += 0.5 * dt * t * inv_i[:, None]
    return x, v, w


def test_trajectory_equals_brute_force_through_many_rebuilds():
    mat = gd.thesis_grain()
    box = gd.Box(length_x_m=7 * D, length_z_m=7 * D)
    rng = np.random.default_rng(5)
    pos = gd.cubic_lattice(box, R, 1.02 * D, 4)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    # a driven intruder ploughing through at constant velocity, across the periodic edge
    # (the grains it would overlap by more than the blow-up limit removed)
    centre = np.array([6.5 * D, 2.5 * D, 3.5 * D])
    gap = pos - centre
    gap[:, 0] -= box.length_x_m * np.round(gap[:, 0] / box.length_x_m)
    pos = pos[np.linalg.norm(gap, axis=1) > 1.5 * D + 0.6 * R]
    radius = np.full(len(pos), R)
    driven = np.zeros(len(pos), bool)
    vel = rng.normal(0, 0.05, pos.shape)
    pos = np.vstack([pos, centre])
    radius = np.append(radius, 1.5 * D)
    driven = np.append(driven, True)
    vel = np.vstack([vel, [0.3, 0.0, 0.0]])
    st = gd.State.spheres(pos, radius, [mat], velocity_m_per_s=vel, driven=driven)
    sim = gd.Simulation(st, box, [mat], 1e-5, skin_m=0.03 * R, sort_every=1)
    n_steps = 1000
    sim.run(n_steps)
    assert sim.n_builds > 30
    x, v, w = brute_force_trajectory(st, box, mat, 1e-5, n_steps)
    d = sim.unwrapped_position_m - x
    # the two sum forces in different orders: round-off, amplified by the dense
    # dynamics, reaches ~1e-9 d after 1000 steps; a missed or doubled pair would
    # show at the scale of an overlap (1e-3 d)
    assert np.abs(d).max() < 1e-8 * D
    assert np.abs(sim.omega_rad_per_s - w).max() < 1e-6 * np.abs(w).max()


def test_periodic_box_equals_explicit_images():
    """A box of width L equals the middle of a 3L x 3L box holding 9 copies of it."""
    mat = gd.thesis_grain()
    box = gd.Box(length_x_m=6 * D, length_z_m=6 * D)
    rng = np.random.default_rng(2)
    pos = gd.cubic_lattice(box, R, 1.02 * D, 4)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    vel = rng.normal(0, 0.05, pos.shape)
    small = gd.Simulation(gd.State.spheres(pos, R, [mat], velocity_m_per_s=vel), box, [mat], 1e-5)
    big_box = gd.Box(length_x_m=18 * D, length_z_m=18 * D)
    shifts = [(a * 6 * D, 0.0, c * 6 * D) for a in range(3) for c in range(3)]
    big_pos = np.vstack([pos + s for s in shifts])
    big = gd.Simulation(
        gd.State.spheres(big_pos, R, [mat], velocity_m_per_s=np.tile(vel, (9, 1))),
        big_box,
        [mat],
        1e-5,
    )
    small.run(1000)
    big.run(1000)
    assert small.n_builds > 5
    ref = small.unwrapped_position_m
    n = len(pos)
    got = big.unwrapped_position_m
    for k, s in enumerate(shifts):
        assert np.abs(got[k * n : (k + 1) * n] - s - ref).max() < 1e-10 * D


@pytest.mark.slow
def test_one_pass_build_equals_count_and_fill_and_falls_back_when_short_of_room():
    mat = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(7)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 5)
    st = gd.State.spheres(pos, R, [mat], velocity_m_per_s=rng.normal(0, 0.1, pos.shape))
    sim = gd.Simulation(st, box, [mat], 1e-5)
    sim.run(4000)  # a bed with lasting contacts
    eng, nl = sim.engine, sim.engine.neighbours
    y0, cx, cy, cz, ncx, ncy, ncz = nl.grid(eng.x)
    cs, ca, _ = KN.bin_particles(eng.x, eng.large, y0, cx, cy, cz, ncx, ncy, ncz)
    args = (
        eng.x,
        eng.radius,
        eng.large,
        np.flatnonzero(eng.large),
        cs,
        ca,
        y0,
        cx,
        cy,
        cz,
        ncx,
        ncy,
        ncz,
        box.length_x_m,
        box.length_z_m,
        nl.skin,
        nl.rmax_small,
    )
    old = (np.arange(sim.n), nl.row_ptr, nl.nbr, nl.hist)
    row_ptr = KN.count_neighbours(*args)
    nbr = np.empty(row_ptr[-1], np.int32)
    hist = np.empty((row_ptr[-1], 3))
    touch = np.empty(sim.n, np.int32)
    KN.fill_neighbours(row_ptr, nbr, hist, touch, *args, *old)
    touch_one = np.empty(sim.n, np.int32)
    one = nl.build_one_pass(eng, args, old, touch_one)
    assert one is not None
    assert np.array_equal(one[0], row_ptr) and np.array_equal(one[1], nbr)
    assert np.array_equal(one[2], hist) and np.count_nonzero(hist) > 100
    # touching pairs per row (the cost weights of the threads' split)
    rows = np.repeat(np.arange(sim.n), np.diff(row_ptr))
    t = sim._touching(eng, rows, nbr.astype(np.int64))
    assert np.array_equal(touch, np.bincount(rows[t], minlength=sim.n))
    assert np.array_equal(touch_one, touch)
    nl.row_ptr = np.zeros_like(nl.row_ptr)  # pretend the last list was empty: no room
    assert nl.build_one_pass(eng, args, old, touch_one) is None


def test_forces_summed_in_any_chunk_split_equal_one_chunk_and_repeat_bit_for_bit():
    """The pair loop's split into thread chunks (own rows written in place, reactions on
    partners outside a chunk in its spill windows) only reorders the sums: a settled
    periodic bed with a driven intruder, many contacts across the periodic x and z edges
    (whose partners can have lower indices than the row), gives the same forces for one
    chunk and for 16, to round-off, and the same bits on every repetition."""
    mat = gd.thesis_grain()
    sim = poured_bed(n_layers=6, width_d=8, seed=11, steps=3000)
    box = sim.box
    s = sim.state
    big = np.vstack([s.position_m, [0.2 * D, 2.0 * D, 7.9 * D]])  # across both edges
    st2 = gd.State.spheres(
        big,
        np.append(s.radius_m, 1.5 * D),
        [mat],
        velocity_m_per_s=np.vstack([s.velocity_m_per_s, [0.1, 0, 0]]),
        omega_rad_per_s=np.vstack([s.omega_rad_per_s, [0, 0, 0]]),
        driven=np.append(np.zeros(s.n, bool), True),
    )
    sim = gd.Simulation(st2, box, [mat], 1e-5, max_overlap_fraction=1.0)
    eng, nl = sim.engine, sim.engine.neighbours
    n_small = sim.n - 1
    rows = np.repeat(np.arange(sim.n), np.diff(nl.row_ptr))
    touching = sim._touching(eng, rows, nl.nbr.astype(np.int64))
    wrapped = np.abs(eng.x[rows, 0] - eng.x[nl.nbr, 0]) > 0.5 * box.length_x_m
    assert np.count_nonzero(touching & wrapped & (nl.nbr < rows)) > 10

    def forces(split):
        nl.chunk_rows = np.asarray(split, np.int64)
        nl.size_spills()
        eng.stats = np.zeros((len(split), 4))
        eng.compute_forces(update=False, step=0)
        return eng.f.copy(), eng.tau.copy(), eng.stats.copy()

    f1, t1, s1 = forces([0, n_small])
    split = np.linspace(0, n_small, 17).astype(np.int64)
    f16, t16, s16 = forces(split)
    for c in range(16):  # every partner of a chunk's rows inside its windows
        lo, hi = split[c], split[c + 1]
        j = nl.nbr[nl.row_ptr[lo] : nl.row_ptr[hi]]
        below, above = nl.spill_len[c]
        assert j.min() >= lo - below and j.max() < hi + above
    assert np.abs(nl.spill_len[:, 0]).max() > 0  # some partners below a chunk
    scale = np.abs(f1).max()
    assert np.abs(f16 - f1).max() < 1e-13 * scale
    assert np.abs(t16 - t1).max() < 1e-13 * np.abs(t1).max()
    assert s16[:, 0].sum() == s1[:, 0].sum() == np.count_nonzero(touching)
    assert np.isclose(s16[:, 1].max(), s1[:, 1].max(), rtol=1e-12)
    for _ in range(30):
        f, t, _s = forces(split)
        assert np.array_equal(f, f16) and np.array_equal(t, t16)


def test_grain_rows_with_one_set_of_linear_constants_give_the_general_loops_forces():
    """The small particles' rows of one species of equal masses run the linear law with
    the species pair's constants (no per-pair species, mass or m_eff lookups): along a
    run with an intruder (its own species) ploughing through a settled bed, each step's
    forces, torques, advanced histories, contact counts and largest overlaps equal the
    general loop's to round-off (1e-13 of the largest force; fastmath may fuse the
    arithmetic differently), with sliding grain-grain contacts among
    them; where the small rows' m_eff is not one value (two sizes of one species) or
    the model is Hertz-Mindlin, the kernel keeps the general loop: the same bits."""
    from graindrag.cpu.engine import uniform_species
    from graindrag.kernels.contact import P_MEFF

    mat = gd.thesis_grain()
    s = poured_bed(n_layers=6, width_d=8, seed=11, steps=3000).state
    n = s.n
    x0 = np.array([0.5 * D, 6.5 * D, 4.0 * D])

    def simulation(radius, model="linear_history", mat=mat):
        st = gd.State.spheres(
            np.vstack([s.position_m, x0]),
            np.append(radius, 1.5 * D),
            [mat, mat],
            species=np.append(np.zeros(n, int), 1),
            velocity_m_per_s=np.vstack([s.velocity_m_per_s, [0.3, -0.05, 0]]),
            omega_rad_per_s=np.vstack([s.omega_rad_per_s, [0, 0, 0]]),
            driven=np.append(np.zeros(n, bool), True),
        )
        sim = gd.Simulation(
            st, gd.Box(length_x_m=8 * D, length_z_m=8 * D), [mat, mat], 1e-5, contact_model=model
        )
        sim.prescribe(
            [n],
            lambda t: ((x0 + np.array([0.3 * t, -0.05 * t, 0]))[None], np.array([[0.3, -0.05, 0]])),
        )
        return sim

    def both(sim, species=None):
        """(uniform path, general loop) of one force evaluation from the same state,
        histories advanced; the state (histories, forces) left as it was.  ``species``:
        the engine's species replaced for the evaluations."""
        eng, nl = sim.engine, sim.engine.neighbours
        saved = nl.hist.copy(), nl.floor_hist.copy(), eng.f.copy(), eng.tau.copy()
        own = eng.species
        if species is not None:
            eng.species = species
        out = []
        for u in (uniform_species(own, eng.large), -1):
            eng._uniform = u
            nl.hist[:], nl.floor_hist[:] = saved[0], saved[1]
            eng.compute_forces(update=True, step=0)
            out.append((eng.f.copy(), eng.tau.copy(), nl.hist.copy(), eng.stats.copy()))
        nl.hist[:], nl.floor_hist[:], eng.f[:], eng.tau[:] = saved
        eng.species = own
        eng._uniform = uniform_species(eng.species, eng.large)
        return out

    sim = simulation(s.radius_m)
    assert sim.engine._uniform == 0 and sim.params[0, 0, P_MEFF] > 0
    assert uniform_species(sim.engine.species, np.zeros(n + 1, bool)) == -1  # intruder a row
    sim.run(300)
    # the constant path runs: with the grains relabelled as the intruder's species (whose
    # own pairs have another m_eff, so another eta_n), it still gives the grains' forces,
    # which the general loop then does not
    # (compared on the grains that neither the intruder's own row, always the general
    # loop, nor the floor, whose contact reads the species, reaches)
    eng, nl = sim.engine, sim.engine.neighbours
    relabelled = np.where(eng.large, eng.species, 1).astype(np.int32)
    apart = ~eng.large.copy()
    apart[nl.floor_idx] = False
    for k in np.flatnonzero(eng.large):
        apart[nl.nbr[nl.row_ptr[k] : nl.row_ptr[k + 1]]] = False
    (fu, _, _, _), (fg, _, _, _) = both(sim)
    (fr, _, _, _), (fgr, _, _, _) = both(sim, relabelled)
    assert sim.params[1, 1, P_MEFF] != sim.params[0, 0, P_MEFF] and apart.sum() > n // 2
    assert np.array_equal(fr[apart], fu[apart])
    assert np.abs(fgr[apart] - fg[apart]).max() > 1e-6 * np.abs(fg[apart]).max()
    sliding = 0
    for _ in range(6):
        sim.run(300)
        (fu, tu, hu, su), (fg, tg, hg, sg) = both(sim)
        assert np.abs(fu - fg).max() <= 1e-13 * np.abs(fg).max()
        assert np.abs(tu - tg).max() <= 1e-13 * np.abs(tg).max()
        assert np.abs(hu - hg).max() <= 1e-12 * np.abs(hg).max()
        assert np.array_equal(su[:, 0], sg[:, 0])  # touching pairs
        assert np.allclose(su[:, 1], sg[:, 1], rtol=1e-12, atol=0)  # largest overlaps
        assert np.abs(fu - fg).max() < np.abs(fg).max() * 1e-6 and np.abs(fg).max() > 0
        sliding = max(sliding, _sliding_contacts(sim, mat.friction, n))
    assert sliding > 5  # the Coulomb cap (history rescaled) is exercised in grain rows
    hertz = gd.thesis_grain(youngs_modulus_Pa=5e6, poisson_ratio=0.3)
    for radius, model, m in (
        (np.where(np.arange(n) % 2, 1.1, 1.0) * R, "linear_history", mat),
        (s.radius_m, "hertz_mindlin", hertz),
    ):
        sim = simulation(radius, model, m)
        sim.run(300)
        (fu, tu, hu, su), (fg, tg, hg, sg) = both(sim)
        assert np.array_equal(fu, fg) and np.array_equal(tu, tg) and np.array_equal(hu, hg)


def _sliding_contacts(sim, friction, n_grains) -> int:
    """Touching grain-grain pairs (ids below ``n_grains``) whose tangential force is at
    the Coulomb limit."""
    c = sim.contact_forces()
    fn = np.einsum("ij,ij->i", c["force_N"], c["normal"])
    ft = c["force_N"] - fn[:, None] * c["normal"]
    grains = (c["id_i"] < n_grains) & (c["id_j"] < n_grains)
    return int(
        np.count_nonzero(grains & (np.linalg.norm(ft, axis=1) >= 0.999 * friction * np.abs(fn)))
    )


def test_contact_count_and_comoving_count_of_intruders_equal_brute_force():
    """contacts_of reads only the large particles' rows; count_moving_along counts on the
    internal order: both equal a brute-force count over every pair / every particle, for
    two touching intruders and for a grain."""
    rng = np.random.default_rng(3)
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    st = random_state(rng, 400, box, with_intruder=True)
    pos, radius, driven = st.position_m, st.radius_m, st.driven
    pos[1] = pos[0] + [4.9 * D, 0.1 * D, 0.0]  # a second intruder touching the first
    radius[1], driven[1] = 2.5 * D, True
    vel = rng.normal(0, 0.1, pos.shape)
    st = gd.State.spheres(pos, radius, [gd.thesis_grain()], driven=driven, velocity_m_per_s=vel)
    sim = gd.Simulation(
        st, box, [gd.thesis_grain()], 1e-5, gravity_m_per_s2=(0, 0, 0), max_overlap_fraction=1.0
    )
    x = sim.position_m
    for p in (0, 1, 5):
        d = x - x[p]
        d[:, 0] -= box.length_x_m * np.round(d[:, 0] / box.length_x_m)
        d[:, 2] -= box.length_z_m * np.round(d[:, 2] / box.length_z_m)
        touch = np.einsum("ij,ij->i", d, d) < (radius + radius[p]) ** 2
        touch[p] = False
        assert sim.contacts_of(p) == np.count_nonzero(touch)
        if p < 2:
            assert touch[1 - p] and np.count_nonzero(touch) > 5
    e = np.array([0.6, 0.0, 0.8])
    speeds = [-0.05, 0.0, 0.07]
    along = sim.velocity_m_per_s @ e
    for skip in (None, 0):
        keep = np.ones(sim.n, bool)
        if skip is not None:
            keep[skip] = False
        want = [np.count_nonzero(along[keep] > s) for s in speeds]
        assert list(sim.count_moving_along(e, speeds, exclude_id=skip)) == want
