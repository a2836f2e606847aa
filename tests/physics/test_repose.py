"""The tilt of graindrag.repose against closed-form results, and a tiny bed end to end.

Analytic cases (each can fail):

- a block (a sphere with its rotation held) on the floor, tilted at a constant rate,
  starts to slide where tan(theta) = mu of its contact with the floor, and slides and
  stops as dv/dt = g (sin theta - mu cos theta) says under the same tilt program (the
  controller driven by that equation instead of the simulation);
- a sphere in the pocket of three fixed touching spheres rolls out over the downhill
  pair where the weight's line leaves their triangle: tan(theta) = 1 / (2 sqrt 2),
  theta = 19.47 deg, whatever the friction (the three normal forces, all through its
  centre, hold it alone).

Not analytic: a tiny bed's theta_max and theta_r lie between 0 and 45 deg, theta_r below
theta_max, and both grow with the grains' friction (0.1 against 0.5).
"""

import json
import math

import numpy as np
import pytest

import graindrag as gd
from graindrag import repose
from helpers import D, R

G = 9.80665


def block_on_floor(mu):
    """One thesis grain resting on the floor at its equilibrium overlap, its rotation held
    (a released body), in a box 8 d_p square."""
    mat = gd.thesis_grain(friction=mu)
    m = mat.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    y = R - m * G / mat.stiffness_normal_N_per_m
    st = gd.State.spheres(np.array([[4 * D, y, 4 * D]]), R, [mat], driven=np.array([True]))
    sim = gd.Simulation(st, gd.Box(length_x_m=8 * D, length_z_m=8 * D), [mat], 1e-5)
    sim.release([0], hold_rotation=True)
    return sim


def analytic_block(protocol, mu, dt=1e-5):
    """The same tilt program on a block obeying m dv/dt = m g (sin theta - mu cos theta)
    while it slides (at rest while tan theta <= mu): the series run_tilt would record."""
    ctl = repose.TiltController(protocol, math.sqrt(G * D))
    v, t, rows = 0.0, 0.0, []
    while not ctl.done:
        for _ in range(protocol.sample_every_steps):
            th = math.radians(ctl.angle(t + dt))
            a = G * (math.sin(th) - mu * math.cos(th))
            v = max(v + a * dt, 0.0) if (v > 0 or a > 0) else 0.0
            t += dt
        rows.append((t, ctl.angle(t), v, ctl.phase))
        ctl.observe(t, v)
    return dict(
        time_s=np.array([r[0] for r in rows]),
        tilt_deg=np.array([r[1] for r in rows]),
        speed_m_per_s=np.array([r[2] for r in rows]),
        phase=[r[3] for r in rows],
        end=ctl.phase,
        theta_turn_deg=ctl.theta_turn,
    )


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_block_on_the_floor_slides_at_tan_theta_equal_friction(mu):
    onset = math.degrees(math.atan(mu))
    protocol = repose.TiltProtocol(
        rate_deg_per_s=20.0,
        start_deg=onset - 1.5,
        approach_rate_deg_per_s=100.0,
        onset_speed=1e-3,
        flow_speed=2e-2,
        stop_hold_s=0.005,
    )
    sim = block_on_floor(mu)
    vs = math.sqrt(G * D)
    series = repose.run_tilt(sim, np.array([True]), protocol, vs)
    got = repose.read_angles(series, protocol, vs)
    want = repose.read_angles(analytic_block(protocol, mu), protocol, vs)
    assert series["end"] == "stopped"
    # no slip before tan(theta) = mu; the lag to 1e-3 sqrt(g d) at 20 deg/s is 0.15 deg
    # (measured 2026-12-25: 0.1575 and 0.1503 deg past arctan(mu), within 1e-4 deg of the
    # equation of motion's; theta_r within 5e-4 deg of it)
    assert onset < got["theta_max_deg"] < onset + 0.3
    assert got["theta_max_deg"] == pytest.approx(want["theta_max_deg"], abs=0.005)
    # it slides on past the turn and stops below arctan(mu), as the equation of motion says
    assert got["theta_r_deg"] < onset
    assert got["theta_r_deg"] == pytest.approx(want["theta_r_deg"], abs=0.005)


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_sphere_rolls_out_of_a_pocket_of_three_at_the_geometric_angle(mu):
    mat = gd.thesis_grain(friction=mu)
    cx, cz, yb = 5 * D, 5 * D, R + 0.01 * D
    s3 = math.sqrt(3.0)
    base = [(cx + R / s3, yb, cz - R), (cx + R / s3, yb, cz + R), (cx - 2 * R / s3, yb, cz)]
    top = (cx, yb + 2 * R * math.sqrt(2 / 3), cz)
    st = gd.State.spheres(
        np.array(base + [top]), R, [mat], driven=np.array([True, True, True, False])
    )
    sim = gd.Simulation(st, gd.Box(length_x_m=10 * D, length_z_m=10 * D), [mat], 1e-5)
    sim.run(2000)  # it sinks into the pocket (1e-4 of its radius) and comes to rest
    tip = math.degrees(math.atan(1 / (2 * math.sqrt(2))))
    # no hold: the sphere that has rolled out hits the floor within 0.1 s
    protocol = repose.TiltProtocol(
        rate_deg_per_s=10.0,
        start_deg=tip - 2.0,
        onset_speed=1e-3,
        flow_speed=1e-2,
        flow_hold_s=0.0,
        down_rate_deg_per_s=2000.0,
    )
    vs = math.sqrt(G * D)
    series = repose.run_tilt(sim, np.array([False, False, False, True]), protocol, vs)
    got = repose.read_angles(series, protocol, vs)
    # measured 2026-12-25: 0.110 deg past the tip at friction 0, 0.136 at 0.5 (0.075 and
    # 0.092 at 5 deg/s: the lag of the growing roll to 1e-3 sqrt(g d))
    assert tip < got["theta_max_deg"] < tip + 0.2, got


def test_a_slip_the_bed_arrests_at_constant_tilt_is_not_the_avalanche():
    """The controller on a made-up speed history: a slip at 10 deg that dies within the
    hold, then an avalanche at 12 deg that stops at 11 deg on the way down."""
    p = repose.TiltProtocol(rate_deg_per_s=10.0, start_deg=8.0, flow_hold_s=0.05)
    ctl = repose.TiltController(p, 1.0)
    rows, t, v = [], 0.0, 0.0
    slip_t = None
    while not ctl.done and t < 5:
        t += 1e-3
        th = ctl.angle(t)
        if ctl.phase == "up" and ctl.slips == 0 and th >= 10.0 and slip_t is None:
            slip_t = t
        if slip_t is not None and ctl.slips == 0:  # 0.2 rising, then decaying
            v = 0.2 * math.exp(-(((t - slip_t) / 0.02) ** 2)) + 0.02 * ((t - slip_t) < 0.01)
        elif th >= 12.0 or ctl.phase in ("hold", "down"):
            v = 0.5 if th > 11.0 else 0.0
        else:
            v = 0.0
        rows.append((t, th, v, ctl.phase))
        ctl.observe(t, v)
    series = dict(
        time_s=np.array([r[0] for r in rows]),
        tilt_deg=np.array([r[1] for r in rows]),
        speed_m_per_s=np.array([r[2] for r in rows]),
        phase=[r[3] for r in rows],
        end=ctl.phase,
        theta_turn_deg=ctl.theta_turn,
        slips=ctl.slips,
    )
    got = repose.read_angles(series, p, 1.0)
    assert got["end"] == "stopped" and got["slips"] == 1
    assert got["theta_max_deg"] == pytest.approx(12.0, abs=0.02)
    assert got["theta_r_deg"] == pytest.approx(11.0, abs=0.02)


def test_bad_input_names_the_field():
    with pytest.raises(gd.ConfigError, match="protocol.rate_deg_per_s"):
        repose.TiltProtocol(rate_deg_per_s=-1.0)
    with pytest.raises(gd.ConfigError, match="protocol.flow_speed"):
        repose.TiltProtocol(onset_speed=0.1, flow_speed=0.05)
    with pytest.raises(gd.ConfigError, match="material"):
        repose.bed_scenario("sand")
    with pytest.raises(gd.ConfigError, match="height_d"):
        repose.bed_scenario(height_d=2.0)
    with pytest.raises(gd.ConfigError, match="grains.friction"):
        repose.bed_scenario({"grains": {"friction": -0.1}})


def test_cli_refuses_an_unknown_material_in_one_line():
    from typer.testing import CliRunner

    from graindrag.cli import app

    res = CliRunner().invoke(app, ["repose", "run", "--material", "sand", "--seeds", "0"])
    assert res.exit_code == 2
    assert res.output.strip().splitlines()[-1].startswith("error: material: must be one of")


@pytest.mark.slow
def test_tiny_bed_end_to_end_angle_grows_with_friction(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path / "cache"))
    protocol = repose.TiltProtocol(rate_deg_per_s=40.0, start_deg=4.0)
    out = {}
    for mu in (0.1, 0.5):
        r = repose.measure(
            {"grains": {"friction": mu}, "dt_s": 1e-5, "name": f"mu{mu}"},
            length_x_d=6.0,
            length_z_d=5.0,
            height_d=5.0,
            seed=0,
            protocol=protocol,
        )
        repose.write_json(tmp_path / "study" / "runs" / f"{repose.run_name(r)}.json", r)
        assert r["stopped"], r["end"]
        assert 0 < r["theta_r_deg"] < r["theta_max_deg"] < 45
        assert r["mu_r"] == pytest.approx(math.tan(math.radians(r["theta_r_deg"])))
        assert r["bed"]["n_base"] > 0 and r["bed"]["state_sha256"]
        assert r["code_version"] and r["cost"]["particle_steps"] > 0
        out[mu] = r
    assert out[0.5]["theta_max_deg"] > out[0.1]["theta_max_deg"]
    assert out[0.5]["theta_r_deg"] > out[0.1]["theta_r_deg"]
    summary = repose.summarize(tmp_path / "study")
    repose.write_json(tmp_path / "study" / "summary.json", summary)
    back = json.loads((tmp_path / "study" / "summary.json").read_text())
    assert back["angle_of_repose"]["mu0.5"]["theta_r_deg"]["values"] == [
        pytest.approx(out[0.5]["theta_r_deg"])
    ]
    from graindrag.extras import missing

    if not missing("studies"):
        assert repose.figure(tmp_path / "study").is_file()
