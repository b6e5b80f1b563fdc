"""Simulated platforms (dcmimu.simulate.platforms) and the filter on them: the physics of the
trajectories, and the bias hold that keeps vehicles and multirotors from inventing a bias."""

import math
import pathlib

import numpy as np
import pytest

from dcmimu import Params, estimate
from dcmimu.errors import InputError
from dcmimu.orientation import quat_conj, quat_mul
from dcmimu.simulate.platforms import (GRADES, PLATFORMS, ground_vehicle, multirotor, platform_recording, walker,
                                       platform_truth)

D = math.pi / 180
#: The default on a platform that never rests (rest detection off): what the mechanisms
#: tested below do when no still period measures the bias (a vehicle that keeps driving, a
#: drone that never hovers long enough); with rest, the zero-rate update takes much of their
#: load on these recordings (the vehicle's stop and straights, the multirotor's hover).
NO_REST = Params().replace(rest=None, motion_bias=None)


@pytest.mark.parametrize("platform", PLATFORMS)
def test_truth_is_consistent(platform):
    """Unit quaternions; each step's rotation is the true rate over the period; the specific
    force is gravity plus the navigation-frame acceleration seen in the body frame."""
    tr = platform_truth(platform, 50.0, duration_s=30.0)
    assert np.allclose(np.linalg.norm(tr.quat, axis=1), 1.0, atol=1e-12)
    dq = quat_mul(quat_conj(tr.quat[:-1]), tr.quat[1:])
    ang = 2 * np.arctan2(np.linalg.norm(dq[:, 1:], axis=1), np.abs(dq[:, 0]))
    assert np.allclose(ang, np.linalg.norm(tr.rate[1:], axis=1) * np.diff(tr.t), atol=1e-9)
    f_nav = quat_mul(quat_mul(tr.quat, np.column_stack((np.zeros(len(tr.t)), tr.f_body))), quat_conj(tr.quat))[:, 1:]
    assert np.allclose(f_nav, tr.acc_nav + [0, 0, tr.g0], atol=1e-9)


def test_vehicle_physics():
    """Moving from t = 0; sustained lateral acceleration of 2-5 m/s^2 in the turns; the yaw rate
    is the lateral acceleration over the speed; level within a few degrees."""
    tr = ground_vehicle(100.0)
    horiz = np.linalg.norm(tr.acc_nav[:, :2], axis=1)
    assert np.percentile(horiz, 90) > 2.0 and horiz.max() < 8.0
    assert np.degrees(np.abs(tr.rate[:, 2])).max() > 20.0  # real turns
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (tr.quat[:, 1] ** 2 + tr.quat[:, 2] ** 2), -1, 1)))
    assert tilt.max() < 6.0
    assert np.abs(tr.acc_nav[:, 2]).max() == 0.0
    assert tr.movement.all()
    # the stop at 60 % of the run (speed zero from 91 to 96 s): the terrain's tilts follow the
    # distance driven, so a vehicle that stands does not turn (they once followed the time, and
    # the stop turned at 0.2-0.3 deg/s, which a filter's zero-rate update took for a bias)
    stop = (tr.t > 91.5) & (tr.t < 95.5)
    assert np.abs(tr.rate[stop]).max() < 1e-9 and np.abs(tr.acc_nav[stop]).max() < 1e-9
    assert np.degrees(np.abs(tr.rate[(tr.t > 80.0) & (tr.t < 86.0), :2])).max() > 0.05  # tilting while it drives


def test_walker_physics():
    """Still for 2 s; then the gait: vertical acceleration peaking at the step frequency
    (1.7-2 Hz), the phone held pitched by about 35 deg with a tilt that wanders by a few
    degrees; several corridor turns (the rate about the vertical over 40 deg/s for a second,
    which the gait's yaw sway never reaches), with the speed cut in them, so the horizontal
    acceleration stays within a walker's 4.5 m/s^2; two stops in which nothing accelerates."""
    from dcmimu.orientation import dcm_from_quat

    tr = walker(100.0, seed=1)
    still = tr.t < 2.0
    assert np.abs(tr.rate[still]).max() == 0.0 and np.abs(tr.acc_nav[still]).max() == 0.0
    assert not tr.movement[still].any() and tr.movement[~still].all()
    z = tr.acc_nav[(tr.t > 5.0) & (tr.t < 25.0), 2]
    spectrum = np.abs(np.fft.rfft(z))
    assert 1.7 <= np.fft.rfftfreq(z.size, 0.01)[spectrum.argmax()] <= 2.0
    tilt = np.degrees(np.arccos(np.clip(dcm_from_quat(tr.quat)[tr.t > 5.0, 2], -1.0, 1.0)))
    assert 30.0 < tilt.mean() < 40.0 and tilt.std() < 8.0
    assert np.linalg.norm(tr.acc_nav[:, :2], axis=1).max() < 4.5
    c = dcm_from_quat(tr.quat)
    turning = np.abs(np.convolve(np.degrees((c * tr.rate).sum(axis=1)), np.ones(100) / 100, "same")) > 40.0
    assert np.count_nonzero(np.diff(turning.astype(int)) == 1) >= 4  # corridor turns, not the gait's sway
    stopped = (np.linalg.norm(tr.acc_nav, axis=1) < 1e-9) & ~still
    assert 4.0 < stopped.sum() / 100.0 < 8.0  # two stops of about 3 s


def test_the_gyro_turned_low_pass_keeps_a_walkers_gait_out_of_the_tilt():
    """Industrial walker at 50 Hz (steps at 1.7-2 Hz, 2 m/s^2 vertical, 1.2 m/s^2 forward): with
    the accelerometer low-pass the default's inclination error stays below 1.05 deg (measured
    0.92; VQF 1.28); without it (the mechanism removed) each step's acceleration tilts the
    estimate, 1.25 deg."""
    sim = platform_recording("walker", 50.0, "industrial", seed=0)
    on = _inclination_rmse(estimate(sim.gyr, sim.acc, t=sim.t), sim)
    off = _inclination_rmse(estimate(sim.gyr, sim.acc, t=sim.t, params=Params().replace(lowpass=None, start=None)), sim)
    assert on < 1.05 and off > 1.2 * on


def test_multirotor_accelerometer_sees_thrust_not_gravity():
    """In flight the specific force stays near the body z axis while the body tilts by tens of
    degrees: the horizontal acceleration hides gravity's direction."""
    tr = multirotor(200.0)
    fly = tr.t > 20.0
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (tr.quat[fly, 1] ** 2 + tr.quat[fly, 2] ** 2), -1, 1)))
    f = tr.f_body[fly]
    off_axis = np.degrees(np.arccos(np.clip(f[:, 2] / np.linalg.norm(f, axis=1), -1, 1)))
    assert np.percentile(tilt, 90) > 20.0
    assert np.percentile(off_axis, 90) < 0.4 * np.percentile(tilt, 90)


def test_recordings_are_seeded_and_validated():
    a = platform_recording("vehicle", 30.0, "consumer", seed=1, duration_s=30.0)
    b = platform_recording("vehicle", 30.0, "consumer", seed=1, duration_s=30.0)
    assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.acc, b.acc)
    assert len(a.t) == 900 and a.rate == 30.0
    off = np.degrees(np.abs(a.gyr_bias_true[0]))
    assert np.all(off <= 5.0) and off.max() > 0.5  # a consumer part, drawn within +-5 deg/s
    ind = platform_recording("vehicle", 30.0, "industrial", seed=1, duration_s=30.0)
    assert np.all(np.degrees(np.abs(ind.gyr_bias_true[0])) <= 0.2 + 1e-6)
    for bad in (dict(platform="boat"), dict(grade="military")):
        with pytest.raises(InputError):
            platform_recording(bad.get("platform", "vehicle"), 30.0, bad.get("grade", "consumer"))
    with pytest.raises(InputError):
        platform_recording("vehicle", 0.0)
    assert set(GRADES) == {"consumer", "industrial"}


def _bias_error_after(res, sim, after_s):
    late = sim.t >= after_s
    return float(np.degrees(np.abs(res.bias[late] - sim.gyr_bias_true[late])).max())


@pytest.mark.parametrize("platform,rate,bound,factor", [("vehicle", 30.0, 6.0, 2.0), ("multirotor", 100.0, 2.0, 3.0),
                                                        ("multirotor", 30.0, 2.0, 3.0),
                                                        ("multirotor", 1000.0, 2.0, 3.0)])
def test_bias_hold_keeps_the_bias_from_absorbing_acceleration(platform, rate, bound, factor):
    """Industrial part (offsets within 0.2 deg/s) on a vehicle in sustained 2-5 m/s^2 turns, or a
    multirotor in aggressive flight, never at rest (NO_REST): with the hold the bias error
    stays below ``bound``; without
    it (the mechanism removed, and the slow-innovation variance that reads its statistics) it
    is at least ``factor`` times larger (the
    vertical axis runs to 7-18 deg/s: the bias that stops the turn; on the vehicle the
    sustained-acceleration variance already keeps part of the turn out, hence 2)."""
    sim = platform_recording(platform, rate, "industrial", seed=0)
    on = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    off = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.replace(bias_hold=None, slow_innovation=None))
    e_on, e_off = _bias_error_after(on, sim, 10.0), _bias_error_after(off, sim, 10.0)
    assert e_on < bound and e_off > factor * e_on


def test_bias_hold_lets_a_handheld_sensor_learn_its_bias():
    """Handheld, consumer part (several deg/s of offset), the rest at the start too short to
    learn it: the accelerometer follows gravity, so the hold stays open and the bias is learnt."""
    sim = platform_recording("handheld", 100.0, "consumer", seed=0)
    res = estimate(sim.gyr, sim.acc, t=sim.t)
    assert _bias_error_after(res, sim, 30.0) < 1.0
    assert np.degrees(np.abs(sim.gyr_bias_true[0])).max() > 2.0


def test_hold_keeps_the_covariance_symmetric_positive_definite():
    """With the hold taking back part of the gain, P (updated for the gain actually used)
    stays symmetric positive definite."""
    sim = platform_recording("multirotor", 50.0, "consumer", seed=2, duration_s=40.0)
    res = estimate(sim.gyr, sim.acc, t=sim.t, cov=True)
    P = res.cov[::50]
    assert np.allclose(P, np.transpose(P, (0, 2, 1)), atol=1e-15)
    # positive semi-definite (the projection onto |c| = 1 leaves no variance along c)
    assert np.linalg.eigvalsh(P).min() > -1e-12 * np.abs(P).max()
    assert (np.diagonal(P, axis1=1, axis2=2) > 0).all()


def _inclination_rmse(res, sim) -> float:
    """Inclination RMSE (deg) against the simulation's truth."""
    from dcmimu.experiments.metrics import rmse

    return rmse(res.quat, sim.quat).inclination


@pytest.mark.parametrize("rate", [30.0, 1000.0])
def test_sustained_acceleration_keeps_a_vehicles_turns_out_of_the_tilt(rate):
    """A vehicle in sustained 2-5 m/s^2 turns (industrial part, never at rest: NO_REST): the specific-force excess
    raises R while the turn lasts, and the inclination error falls by at least a quarter
    against the same filter without it (the mechanism removed, all else equal); the bias
    error falls with it, since the turn no longer tilts c and the bias that would follow."""
    sim = platform_recording("vehicle", rate, "industrial", seed=0)
    on = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    off = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.replace(sustained=None))
    assert _inclination_rmse(on, sim) < 0.75 * _inclination_rmse(off, sim)
    assert _bias_error_after(on, sim, 10.0) < 0.6 * _bias_error_after(off, sim, 10.0)


def _level_run(acc_x, params, rate=100.0):
    """A level, still gyroscope (no rotation) and an accelerometer that adds ``acc_x`` (m/s^2,
    per sample) along x: the true attitude stays level. Returns the final tilt (deg)."""
    n = len(acc_x)
    acc = np.column_stack((acc_x, np.zeros(n), np.full(n, 9.8189)))
    res = estimate(np.zeros((n, 3)), acc, rate=rate, params=params.replace(rest=None, motion_bias=None))
    return np.degrees(np.arccos(np.clip(res.dcm[:, 2], -1.0, 1.0)))


def test_sustained_excess_is_a_lasting_acceleration_not_motion_that_comes_and_goes():
    """A lasting 5 m/s^2 (27 deg of apparent tilt), 5 s after it began: with the excess the
    estimate has followed the false vertical at most 85 % as far as without (an acceleration
    that lasts forever still wins in the end: R grows, it does not stop the update). A
    zero-mean 3 m/s^2 oscillation at 2 Hz leaves no lasting excess: the estimate is the same
    with and without (to 0.05 deg)."""
    t = np.arange(1000) / 100.0
    step = np.where(t >= 5.0, 5.0, 0.0)
    with_it = _level_run(step, Params())[-1]
    without = _level_run(step, Params().replace(sustained=None))[-1]
    assert without > 20.0 and with_it < 0.85 * without
    wave = 3.0 * np.sin(2 * np.pi * 2.0 * t)
    assert np.abs(_level_run(wave, Params()) - _level_run(wave, Params().replace(sustained=None))).max() < 0.05


@pytest.mark.parametrize("platform", ["vehicle", "multirotor"])
def test_horizontal_bias_is_learnt_slowly_while_the_vertical_one_is_held(platform):
    """Consumer part (offsets up to 5 deg/s, no rest to measure them: NO_REST): the hold lets a fifth of
    the correction of the horizontal bias components through (they tilt the estimate, and the
    accelerometer shows that tilt over time), so the inclination error falls by at least a
    third (measured: 4.5 against 9.6 deg, 3.9 against 7.1) and the error of those components
    (mean after the first 10 s: 0.8-0.9 against 2.1-2.9 deg/s) by almost half against holding
    every component alike (the mechanism removed); the vertical component stays held, so the
    shared robot bags' |b_z| bound holds (test_recordings). (The largest error is the vertical
    offset's own size either way: no reference tells a bias about gravity on these platforms.)"""
    sim = platform_recording(platform, 100.0, "consumer", seed=0)
    on = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    alike = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.with_values({"bias_hold.horizontal": 1.0}))
    assert _inclination_rmse(on, sim) < 0.65 * _inclination_rmse(alike, sim)
    assert _horizontal_bias_error(on, sim, 10.0) < 0.55 * _horizontal_bias_error(alike, sim, 10.0)


def _horizontal_bias_error(res, sim, after_s):
    """Mean |bias error| across the true gravity direction after ``after_s`` (deg/s)."""
    from dcmimu.orientation import dcm_from_quat

    late = sim.t >= after_s
    c = dcm_from_quat(sim.quat[late])
    e = res.bias[late] - sim.gyr_bias_true[late]
    e -= (e * c).sum(axis=1, keepdims=True) * c
    return float(np.degrees(np.linalg.norm(e, axis=1)).mean())


VEHICLES = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "vehicles"
#: The issue's targets on the shared robot bags, with VQF 2.1.2's measured errors (inclination,
#: yaw change, deg): |b| within 1 deg/s; yaw change <= max(1.1 VQF, VQF + 1); inclination
#: <= max(1.1 VQF, VQF + 0.2).
BAG_VQF = {"husky_test1.bag": (0.36, 21.1), "jackal_test2.bag": (1.03, 0.6)}


@pytest.mark.parametrize("bag", sorted(BAG_VQF))
def test_shared_robot_bags_meet_the_targets(bag):
    """The default on the two shared ground-robot bags (driving from the first sample): no
    invented bias, yaw change and inclination within the targets against VQF."""
    pytest.importorskip("rosbags")
    path = VEHICLES / bag
    if not path.exists():
        pytest.skip(f"{path} not found (../shared is only on the developers' machines)")
    from dcmimu.experiments import recordings as R

    case = R.case_from_file(path)
    s = R.score(case, R.dcmimu_estimator(Params())(case))
    vqf_incl, vqf_yaw = BAG_VQF[bag]
    assert max(s.bias_max) < 1.0
    assert s.yaw_change <= max(1.1 * vqf_yaw, vqf_yaw + 1.0)
    assert s.inclination <= max(1.1 * vqf_incl, vqf_incl + 0.2)


def test_heading_drift_of_a_vehicle_stays_bounded_by_the_hold():
    """Yaw change against the truth on the industrial vehicle (100 Hz, seed 0), never at rest
    (NO_REST; with rest, its stop and straights measure the bias too): the bias about
    the vertical is held, so the heading drifts by the true offset's share only (yaw-change
    RMSE under 30 deg over the drive, VQF 2.1.2 58 deg; drift rate measured 0.2 deg/min, VQF
    37); without the hold the invented z bias turns it by more than three times as much
    (drift 278 deg/min)."""
    from dcmimu.experiments import recordings as R

    sim = platform_recording("vehicle", 100.0, "industrial", seed=0)
    case = R.case_from_simulation("vehicle", sim)
    on = R.score(case, R.dcmimu_estimator(NO_REST)(case))
    off = R.score(case, R.dcmimu_estimator(NO_REST.replace(bias_hold=None, slow_innovation=None))(case))
    assert on.yaw_change < 30.0 and off.yaw_change > 3.0 * on.yaw_change
    assert on.yaw_drift < 18.0 < 100.0 < off.yaw_drift


def test_the_hold_opens_when_the_accelerometer_clearly_follows_gravity():
    """A handheld consumer part (the accelerometer follows gravity: w around 0.9), its bias
    learnt in motion only (NO_REST; with rest, the 2 s at the start measure it): with the hold
    open above w = 0.7 the offset is learnt faster and the inclination error falls by at least
    4 % (1.30 against 1.38 deg) against a hold of 1 - w throughout (the mechanism removed); a vehicle's w stays far
    below the ramp, so its result is the same to the last bit."""
    sim = platform_recording("handheld", 100.0, "consumer", seed=0)
    on = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    off = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.with_values({"bias_hold.open_above": 0.0}))
    assert _inclination_rmse(on, sim) < 0.96 * _inclination_rmse(off, sim)
    veh = platform_recording("vehicle", 100.0, "industrial", seed=0, duration_s=60.0)
    a = estimate(veh.gyr, veh.acc, t=veh.t)
    b = estimate(veh.gyr, veh.acc, t=veh.t, params=Params().with_values({"bias_hold.open_above": 0.0}))
    assert np.array_equal(a.quat, b.quat)


@pytest.mark.parametrize("rate", [30.0, 1000.0])
def test_the_follow_weight_is_meaningful_from_the_first_windows(rate):
    """A handheld part picked up already in motion (the recording starts 5 s into the
    simulated handheld's turning): the follow statistics are averages normalised by the weight
    of the windows seen so far, so the hold opens within the first second; averaged from
    zero (the weight left out) D is underestimated for the first follow_s seconds and the hold
    stays mostly shut for about two (mean hold fraction over the first 2 s: 0.1 against 0.35)."""
    from dcmimu import DCMIMU
    from dcmimu._kernels import layout as L

    sim = platform_recording("handheld", rate, "consumer", seed=0, duration_s=30.0)
    s0 = int(5 * rate)
    f = DCMIMU()
    held = []
    for k in range(s0, s0 + int(2 * rate)):
        f.update(np.ascontiguousarray(sim.gyr[k]), np.ascontiguousarray(sim.acc[k]), float(sim.dt[k]))
        held.append(f._st[L.I_HOLDF])
    assert np.mean(held) < 0.15
    assert np.mean(held[int(rate):]) < 0.05


def test_a_recording_started_later_is_the_tail_of_the_whole():
    """platform_recording(start_s=3) is the same draw logged from 3 s on: every array the
    tail of the full recording's, times from zero, the truth still consistent."""
    full = platform_recording("handheld", 50.0, "consumer", seed=1, duration_s=20.0)
    late = platform_recording("handheld", 50.0, "consumer", seed=1, duration_s=20.0, start_s=3.0)
    k = 150
    assert len(late.t) == len(full.t) - k and late.t[0] == 0.0
    assert np.allclose(late.t, full.t[k:] - full.t[k], atol=1e-12)
    for a, b in ((late.gyr, full.gyr), (late.acc, full.acc), (late.quat, full.quat),
                 (late.gyr_bias_true, full.gyr_bias_true), (late.truth.f_body, full.truth.f_body)):
        assert np.array_equal(a, b[k:])
    assert late.movement.all() and not full.movement[:100].any()
    with pytest.raises(InputError, match="leaves no recording"):
        platform_recording("handheld", 50.0, seed=1, duration_s=20.0, start_s=25.0)
    with pytest.raises(InputError, match="non-negative"):
        full.after(-1.0)


@pytest.mark.parametrize("rate", [30.0, 1000.0])
def test_the_start_window_spans_a_step_so_a_start_in_motion_does_not_become_a_bias(rate):
    """A handheld logged only once it is carried and turned (from 3 s on, industrial part:
    its true offsets 0.1-0.2 deg/s). The start window's mean must span the slowest motion it
    averages out: over 0.5 s (a step cycle) c starts 1.5 deg off, over the former 0.25 s
    5 deg off, and the bias takes up part of that error (measured at 100 Hz; inclination
    0.34-0.35 deg against 0.63-0.67, bias error after 10 s 0.18-0.19 deg/s against 0.43-0.44;
    VQF 2.1.2 0.31-0.33 deg and 0.09 deg/s)."""
    sim = platform_recording("handheld", rate, "industrial", seed=0, start_s=3.0)
    on = estimate(sim.gyr, sim.acc, t=sim.t)
    short = estimate(sim.gyr, sim.acc, t=sim.t, params=Params().with_values({"start.window_s": 0.25}))
    assert _inclination_rmse(on, sim) < 0.45 < 0.55 < _inclination_rmse(short, sim)
    assert _bias_error_after(on, sim, 10.0) < 0.3 < 0.35 < _bias_error_after(short, sim, 10.0)


@pytest.mark.parametrize("rate", [30.0, 100.0])
def test_a_start_in_flight_waits_until_the_mean_is_gravity(rate):
    """A multirotor logged from 30 s on, in the middle of its manoeuvres (consumer part, seed
    0). Its 0.5 s mean holds the thrust of a manoeuvre: its magnitude is 0.6-0.8 m/s² off g0
    and its direction 9 deg off. The start goes on up to 2 s while that lasts (measured at
    30 / 100 / 1000 Hz: inclination 6.84 / 6.44 / 6.52 deg against 7.57 / 7.18 / 7.13
    without, VQF 2.1.2 7.4-7.5). A start in hover is left alone, to the last bit."""
    flying = platform_recording("multirotor", rate, "consumer", seed=0, start_s=30.0)
    off = Params().with_values({"start.extend_s": 0.0})
    on_err = _inclination_rmse(estimate(flying.gyr, flying.acc, t=flying.t), flying)
    off_err = _inclination_rmse(estimate(flying.gyr, flying.acc, t=flying.t, params=off), flying)
    assert on_err < 6.9 < 7.1 < off_err
    assert on_err < 0.92 * off_err
    hover = platform_recording("multirotor", rate, "consumer", seed=0, duration_s=20.0)
    a = estimate(hover.gyr, hover.acc, t=hover.t)
    b = estimate(hover.gyr, hover.acc, t=hover.t, params=off)
    assert np.array_equal(a.quat, b.quat) and np.array_equal(a.bias, b.bias)


@pytest.mark.parametrize("rate", [30.0, 100.0])
def test_the_start_windows_changes_of_c_do_not_turn_the_heading(rate):
    """The same multirotor logged in flight, industrial part: over its extended start window
    c follows a mean that swings by 10-18 deg. Only c is set there; the first row is projected
    onto it as after an update, so each change is a tilt. Rebuilt from the yaw angle, the row
    kept the Euler yaw through those changes, and the heading was about 6 deg off by 2 s
    (measured: heading error at 2 s 0.8 / 1.9 deg at 30 / 100 Hz, before 10.9 at 100 Hz;
    yaw-change RMSE 11.0 / 12.1 deg, 10.6 / 8.2 with bias_hold.noise_z 0, and before the fix
    17.6 / 16.9 with noise_z 0; VQF 2.1.2 10.1 / 11.9)."""
    from dcmimu.experiments.metrics import error_angles

    sim = platform_recording("multirotor", rate, "industrial", seed=0, start_s=30.0)
    res = estimate(sim.gyr, sim.acc, t=sim.t)
    heading = np.degrees(error_angles(res.quat, sim.quat, None, remove_heading="first")["heading_signed"])
    assert abs(heading[int(2.0 * rate)]) < 4.0
    assert math.sqrt(np.mean(heading ** 2)) < 13.5


@pytest.mark.parametrize("rate", [30.0, 1000.0])
def test_the_fill_penalty_is_waived_where_the_accelerometer_follows_gravity(rate):
    """A handheld logged from 3 s on with an unknown bias of (4, -4, 2) deg/s (industrial part):
    while its low-pass fills, R/W would slow the learning of that bias; the hand's accelerometer
    follows gravity, the hold opens, and the penalty is waived (measured at 30 / 100 / 1000 Hz:
    0.79 / 0.80 / 0.81 deg against 0.88 / 0.89 / 0.90 with R/W). A vehicle's accelerometer
    does not follow gravity: its start keeps the penalty (bias within 0.01 deg/s)."""
    off = Params().with_values({"lowpass.fill_follow": False})
    hand = platform_recording("handheld", rate, "industrial", seed=0, start_s=3.0).with_gyr_bias(
        np.radians([4.0, -4.0, 2.0]))
    on_err = _inclination_rmse(estimate(hand.gyr, hand.acc, t=hand.t), hand)
    off_err = _inclination_rmse(estimate(hand.gyr, hand.acc, t=hand.t, params=off), hand)
    assert on_err < 0.84 < 0.86 < off_err
    car = platform_recording("vehicle", rate, "consumer", seed=0)
    a = estimate(car.gyr, car.acc, t=car.t)
    b = estimate(car.gyr, car.acc, t=car.t, params=off)
    assert np.degrees(np.abs(a.bias - b.bias)).max() < 0.01
    assert abs(_inclination_rmse(a, car) - _inclination_rmse(b, car)) < 0.01


@pytest.mark.parametrize("rate", [30.0, 100.0, 1000.0])
def test_slow_innovation_keeps_a_multirotors_thrust_out_of_the_tilt(rate):
    """Industrial multirotor (its accelerometer reads the thrust along body z: it does not
    follow gravity, u about 0.95), never at rest (NO_REST): the variance of the slow innovation raises R while it tilts,
    so the inclination error stays well below VQF 2.1.2's 3.33-3.35 deg there (measured
    2.53-2.65); without it (the mechanism removed) it is 4.3-4.6 deg."""
    sim = platform_recording("multirotor", rate, "industrial", seed=0)
    on = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    off = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.replace(slow_innovation=None))
    assert _inclination_rmse(on, sim) < 3.0 < 4.0 < _inclination_rmse(off, sim)


def test_slow_innovation_stays_out_where_the_accelerometer_follows_gravity():
    """A handheld part (kappa about 1): the innovation there is the estimate's own error, and
    the term adds (almost) nothing, so reading it as acceleration cannot lock a tilt error in
    (the paper's r_a2 trap): the simulated handheld moves by less than 1 %, and BROAD-like
    motion with a 4 deg/s bias learnt from motion is not slowed (within 2 %)."""
    sim = platform_recording("handheld", 100.0, "consumer", seed=0)
    on = _inclination_rmse(estimate(sim.gyr, sim.acc, t=sim.t), sim)
    off = _inclination_rmse(estimate(sim.gyr, sim.acc, t=sim.t, params=Params().replace(slow_innovation=None)), sim)
    assert abs(on - off) < 0.01 * off
    biased = sim.with_gyr_bias(np.radians([4.0, -4.0, 2.0]))
    late = slice(int(5 * 100.0), None)  # from the first moving sample on, as BROAD's from-motion test
    g, a, t = biased.gyr[late], biased.acc[late], biased.t[late]
    from dcmimu.experiments.metrics import rmse

    on = rmse(estimate(g, a, t=t).quat, biased.quat[late]).inclination
    off = rmse(estimate(g, a, t=t, params=Params().replace(slow_innovation=None)).quat, biased.quat[late]).inclination
    assert on < 1.02 * off


def test_slow_innovation_needs_the_hold_statistics():
    with pytest.raises(InputError, match="slow_innovation=None"):
        Params(bias_hold=None)
    assert Params(bias_hold=None, slow_innovation=None).slow_innovation is None
    # a parameters file from before the group existed, with the hold off, loads as the filter it was
    assert Params.from_dict({"bias_hold": None}) == Params(bias_hold=None, slow_innovation=None)
    with pytest.raises(InputError, match="slow_innovation=None"):
        Params.from_dict({"bias_hold": None, "slow_innovation": {"r_s": 3.0}})


def test_the_rate_condition_off_keeps_the_filter_finite():
    """bias_hold.tilt_rate = 0 (the rate condition off, an ablation row): the follow weight
    and the slow-innovation variance both read D / (D + tilt_rate^2), which is 0/0 before the
    first window; it must count as "no evidence", not NaN (a NaN variance restarted the
    filter at every step: BROAD 17 deg)."""
    sim = platform_recording("handheld", 100.0, "consumer", seed=0, duration_s=30.0)
    res = estimate(sim.gyr, sim.acc, t=sim.t, params=Params().with_values({"bias_hold.tilt_rate": 0.0}))
    assert not np.any(res.status == 3) and np.isfinite(res.quat).all()
    assert _inclination_rmse(res, sim) < 3.0


def _vibrating_start(rate, first_tilt_deg=10.0, noise=0.5, seconds=2.0, seed=3):
    """A level sensor at rest whose first accelerometer sample is tilted by first_tilt_deg (a
    vibration spike), the others gravity plus white noise (m/s^2); the gyroscope reads 0."""
    n = int(seconds * rate)
    rng = np.random.default_rng(seed)
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + noise * rng.standard_normal((n, 3))
    t0 = math.radians(first_tilt_deg)
    acc[0] = 9.81 * np.array([math.sin(t0), 0.0, math.cos(t0)])
    return np.zeros((n, 3)), acc


def _tilt_deg(res):
    return np.degrees(np.arccos(np.clip(res.dcm[:, 2], -1.0, 1.0)))


@pytest.mark.parametrize("rate", [30.0, 200.0, 1000.0])
def test_start_window_takes_the_mean_instead_of_the_first_sample(rate):
    """The first sample 10 deg off: with the start window, c is the mean of the samples so
    far, so after the window (0.25 s) the tilt is the mean's error (under 2.5 deg at 30 Hz,
    eight samples; 0.4 deg at 200 Hz); without it
    (the mechanism removed) the update, trusting that one sample to p_dcm2_accel_init, is
    still more than 5 deg off at 0.5 s. Every step is a full one (status 0), P stays
    symmetric positive semi-definite (c's unit norm leaves one direction without variance)."""
    gyr, acc = _vibrating_start(rate)
    on = estimate(gyr, acc, rate=rate, cov=True)
    off = estimate(gyr, acc, rate=rate, params=Params(start=None))
    after = slice(int(0.3 * rate), int(0.6 * rate))
    assert _tilt_deg(on)[after].max() < (2.5 if rate < 50 else 1.0)
    assert _tilt_deg(off)[after].min() > 5.0
    assert (on.status == 0).all()
    assert np.allclose(on.cov, np.swapaxes(on.cov, 1, 2), atol=0.0)
    assert (np.linalg.eigvalsh(on.cov[: int(0.5 * rate)]) > -1e-12).all()


def test_start_window_leaves_a_given_start_and_a_continued_state_alone():
    """init="params" (c given by x0) takes no start window, and a state carried over from an
    earlier part takes no new one: the results are those with start=None, bit for bit."""
    gyr, acc = _vibrating_start(100.0)
    on = estimate(gyr, acc, rate=100.0, init="params")
    off = estimate(gyr, acc, rate=100.0, params=Params(start=None), init="params")
    assert np.array_equal(on.quat, off.quat)
    first = estimate(gyr[:50], acc[:50], rate=100.0)
    assert not np.array_equal(first.quat, estimate(gyr[:50], acc[:50], rate=100.0, params=Params(start=None)).quat)
    on = estimate(gyr[50:], acc[50:], rate=100.0, state=first.state)
    off = estimate(gyr[50:], acc[50:], rate=100.0, params=Params(start=None), state=first.state)
    assert np.array_equal(on.quat, off.quat)


def test_start_window_needs_the_lowpass():
    with pytest.raises(InputError, match="start=None"):
        Params(lowpass=None)
    assert Params.from_dict({"lowpass": None}) == Params(lowpass=None, start=None)
    with pytest.raises(InputError, match="window_s"):
        Params(start=Params().start.replace(window_s=-1.0))


# ---- rest under vibration, and the vertical component of the zero-rate update ------------------------

#: The rest detection as it was before it tolerated vibration (0.2 m/s² of accelerometer
#: deviation, the drift tolerance fixed at 0.02 m/s²).
QUIET_REST_ONLY = Params().with_values({"rest.acc_thresh": 0.2, "rest.drift_per_vibration": 0.0})


@pytest.mark.parametrize("platform,rate", [("vehicle", 30.0), ("multirotor", 100.0)])
def test_rest_is_found_on_a_running_platform(platform, rate):
    """Consumer part (offsets up to 5 deg/s): the vehicle's stop and straights, the multirotor's
    hover, with engine or motor vibration (0.5-2 m/s² RMS, aliased at 30 Hz): rest is detected and
    the zero-rate update measures the offset (bias error after 10 s under 1 deg/s, heading drift
    under 10 deg/min; measured 0.70 / 4.4 and 0.17 / 0.9); with the rest detection of before
    (the mechanism removed) rest is never found and the offset stays (2.9 deg/s, 150-170 deg/min)."""
    from dcmimu.experiments import recordings as R

    sim = platform_recording(platform, rate, "consumer", seed=0)
    case = R.case_from_simulation(platform, sim)
    on = R.score(case, R.dcmimu_estimator(Params())(case))
    off = R.score(case, R.dcmimu_estimator(QUIET_REST_ONLY)(case))
    assert on.bias_error < 1.0 and on.yaw_drift < 10.0
    assert off.bias_error > 2.0 and off.yaw_drift > 100.0


def _turn_on_the_spot(steady_s, rate=50.0, seed=0):
    """A level ground robot that drives from its first sample (yaw rate varying by 10-25 deg/s),
    turns on the spot at a steady 6.5 deg/s for ``steady_s`` seconds from t = 8 s, then drives on;
    vibrating (0.6 m/s², 0.3 deg/s white); gyroscope offsets (0.1, -0.1, 0.2) deg/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(40 * rate)) / rate
    w = np.radians(15.0) * np.sin(2 * np.pi * 0.3 * t) + np.radians(10.0) * np.sin(2 * np.pi * 0.7 * t + 1.0)
    w[(t >= 8.0) & (t < 8.0 + steady_s)] = np.radians(6.5)
    bias = np.radians([0.1, -0.1, 0.2])
    gyr = np.column_stack((np.zeros_like(t), np.zeros_like(t), w)) + bias + rng.normal(0, np.radians(0.3), (t.size, 3))
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.6, (t.size, 3))
    return t, gyr, acc


def test_a_steady_turn_about_the_vertical_is_not_taken_for_a_bias():
    """A robot turning on the spot at a steady 6.5 deg/s for 3 s after driving (as the shared
    Husky bag does at 4-6 s): still, vibrating, the accelerometer unmoved, so rest is detected;
    the vertical component waits rest.vertical_s = 8 s, the turn ends first, and |b_z| stays
    under 0.1 deg/s (measured 0.04); measured from the start of rest (the mechanism removed), the
    turn becomes a 6.5 deg/s bias that the gate then keeps for the rest of the drive. (A steady
    turn longer than vertical_s is taken for a bias all the same: no sensor here tells them apart.)"""
    t, g, a = _turn_on_the_spot(3.0)
    on = estimate(g, a, t=t)
    off = estimate(g, a, t=t, params=Params().with_values({"rest.vertical_s": 0.0}))
    assert np.degrees(np.abs(on.bias[:, 2])).max() < 0.1
    assert np.degrees(np.abs(off.bias[-1, 2])) > 5.0


def _still_after(first_s, rate=100.0, seed=0):
    """``first_s`` seconds of turning about the vertical (up to 40 deg/s), then 3 s still; level,
    offsets (0.3, -0.2, 0.4) deg/s, industrial noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int((first_s + 3.0) * rate)) / rate
    w = np.where(t < first_s, np.radians(40.0) * np.sin(np.pi * t / max(first_s, 1e-9)), 0.0)
    bias = np.radians([0.3, -0.2, 0.4])
    gyr = np.column_stack((np.zeros_like(t), np.zeros_like(t), w)) + bias + rng.normal(0, np.radians(0.05), (t.size, 3))
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.01, (t.size, 3))
    return t, gyr, acc, bias


def test_a_still_start_measures_the_vertical_bias_at_once():
    """Still from the first sample (no turn can have begun): after 3 s every component is
    measured (within 0.03 deg/s; a handheld set down, a robot before it drives). Still after a
    turn, the same 3 s measure the components across the vertical only; the vertical one waits
    for rest.vertical_s (its error is still the whole 0.4 deg/s), or is measured at once with it 0."""
    t, g, a, b = _still_after(0.0)
    np.testing.assert_allclose(np.degrees(estimate(g, a, t=t).bias[-1] - b), 0.0, atol=0.03)
    t, g, a, b = _still_after(1.0)
    e = np.degrees(estimate(g, a, t=t).bias[-1] - b)
    assert np.all(np.abs(e[:2]) < 0.06) and abs(e[2]) > 0.35
    e0 = np.degrees(estimate(g, a, t=t, params=Params().with_values({"rest.vertical_s": 0.0})).bias[-1] - b)
    # (measured 0.015, 0.007, 0.063: at a quiet rest the low-passed rate is trusted sooner, and
    # when the rest begins 1.5 s after a 40 deg/s turn it still carries 0.6 deg/s of the turn)
    assert np.all(np.abs(e0) < 0.08)


def test_the_raw_accelerometer_is_trusted_at_a_quiet_rest_only():
    """At rest the raw accelerometer sample is the measurement (rest.acc_r2) only while the
    accelerometer is quiet (rest.quiet_acc 0.2 m/s²): the vehicle's and the multirotor's rests
    vibrate, so their results are those without the raw-sample update to the last bit; the
    handheld's rest is quiet, and it is used there. (Trusted while vibrating, it costs the shared
    Husky bag 0.1 deg of inclination: 0.49 against 0.39.)"""
    plain = Params().with_values({"rest.acc_r2": 0.0})
    for platform in ("vehicle", "multirotor", "handheld"):
        sim = platform_recording(platform, 100.0, "industrial", seed=0, duration_s=60.0)
        a = estimate(sim.gyr, sim.acc, t=sim.t)
        b = estimate(sim.gyr, sim.acc, t=sim.t, params=plain)
        assert np.array_equal(a.quat, b.quat) == (platform != "handheld"), platform


def _vehicle_score(params, rate=30.0, grade="industrial"):
    from dcmimu.experiments import recordings as R

    sim = platform_recording("vehicle", rate, grade, seed=0)
    case = R.case_from_simulation("vehicle", sim)
    return R.score(case, R.dcmimu_estimator(params)(case))


@pytest.mark.parametrize("rate", [30.0, 100.0])
def test_a_sustained_acceleration_keeps_the_hold_from_fading_after_a_stop(rate):
    """Industrial part (offsets within 0.2 deg/s), a vehicle that stops now and then: each stop
    measures the bias well, and the hold's fade would then let the turns and braking that
    follow teach it a bias. The slow innovation keeps the hold on: bias error after 10 s under
    0.3 deg/s (measured 0.21 at both rates; 0.24 with the motion-bias std of 0.3 deg/s before);
    with slow_innovation.hold_std = 0 (the mechanism removed) 0.54-0.60 (0.76 before)."""
    on = _vehicle_score(Params(), rate)
    off = _vehicle_score(Params().with_values({"slow_innovation.hold_std": 0.0}), rate)
    assert on.bias_error < 0.3
    assert off.bias_error > 0.5


def test_the_motion_bias_memory_keeps_only_what_the_accelerometer_supported():
    """The same vehicle: the offset its motion taught the bias is mostly its accelerations (the
    accelerometer does not follow gravity, the hold is shut), and kept whole it comes back at
    every start after a stop: bias error 0.35 deg/s against 0.21 with memory_follow (0.33
    against 0.28 with the motion-bias std of 0.3 deg/s before; 0.40 against 0.33 before quiet
    rests measured the bias more closely, rest.quiet_gyr; 0.71 against 0.40 before the
    horizontal share faded after a rest, which keeps most of that offset from being learnt in
    the first place)."""
    on = _vehicle_score(Params())
    off = _vehicle_score(Params().with_values({"motion_bias.memory_follow": False}))
    assert on.bias_error < 0.30
    assert off.bias_error > on.bias_error + 0.04


def test_the_new_hold_and_memory_options_leave_a_handheld_alone():
    """Where the accelerometer follows gravity (the simulated handheld: the hold open, its slow
    innovation small) neither option changes the estimates by more than 1e-3 deg/s or deg
    (measured 1e-5 and less)."""
    sim = platform_recording("handheld", 100.0, "consumer", seed=0)
    base = estimate(sim.gyr, sim.acc, t=sim.t, params=Params())
    for change in ({"slow_innovation.hold_std": 0.0}, {"motion_bias.memory_follow": False}):
        other = estimate(sim.gyr, sim.acc, t=sim.t, params=Params().with_values(change))
        assert np.degrees(np.abs(base.bias - other.bias).max()) < 1e-3
        cosang = np.clip(np.sum(base.dcm * other.dcm, axis=1), -1.0, 1.0)
        assert np.degrees(np.arccos(cosang).max()) < 1e-3


def test_after_a_rest_the_horizontal_leak_closes():
    """The same vehicle at 100 Hz: once a stop has measured the bias, the fifth of the
    horizontal correction that the hold lets through (there to learn a bias nothing else
    measures) is its turns' and braking's acceleration. With the share faded as the hold is
    (bias_hold.horizontal_fade) the bias error after 10 s is 0.19 deg/s; with it off (the
    mechanism removed) 0.23 (0.21 against 0.29 with bias_hold.noise_z 0, before; 0.26
    against 0.37 with the motion-bias std of 0.3 deg/s before that: the smaller variance added
    at each start leaves less for the leak to move)."""
    on = _vehicle_score(Params(), 100.0)
    off = _vehicle_score(Params().with_values({"bias_hold.horizontal_fade": False}), 100.0)
    assert on.bias_error < 0.21
    assert off.bias_error > on.bias_error + 0.03


def test_without_a_rest_the_horizontal_share_stays():
    """Before any rest nothing has measured the horizontal bias, and the leak is how it is
    learnt: on a platform that never rests the option changes nothing, to the last bit."""
    sim = platform_recording("vehicle", 50.0, "consumer", seed=0, duration_s=60.0)
    a = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST)
    b = estimate(sim.gyr, sim.acc, t=sim.t, params=NO_REST.with_values({"bias_hold.horizontal_fade": False}))
    assert np.array_equal(a.quat, b.quat) and np.array_equal(a.bias, b.bias)


def _rest_breaks(params, rate, seconds=60.0, noise=0.055, seed=3):
    """A sensor lying still after a short turn about the vertical (gyroscope bias and white
    noise, accelerometer white noise of ``noise`` m/s² per axis: BROAD's quiet IMU), streamed:
    how often a detected rest ends. (The turn makes it a rest after motion: in a still start a
    drift the test cannot explain is a slow tilt, a weaker rest, not an end; rest.start_tilt.)"""
    from dcmimu import DCMIMU
    from dcmimu._kernels import dcm as K

    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    gyr = np.radians([0.3, -0.2, 0.25]) + rng.normal(0.0, np.radians(0.1), (n, 3))
    gyr[: int(rate), 2] += np.radians(30.0)
    acc = np.array([0.0, 0.0, 9.8]) + rng.normal(0.0, noise, (n, 3))
    f = DCMIMU(params)
    breaks, was = 0, False
    for g, a in zip(gyr, acc):
        f.update(g, a, 1.0 / rate)
        now = f.get_state().raw[K.I_REST] == 1.0
        breaks += was and not now
        was = now
    return breaks


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_the_drift_test_allows_for_its_own_noise(rate):
    """A still sensor stays at rest: the accelerometer low-pass's own noise grows as the rate
    falls (its variance is 2k/(2 - k) of the sample's, k the gain per sample), and with the fixed
    0.02 m/s² alone (rest.drift_noise 0, the mechanism removed) it breaks a minute of stillness
    into pieces at these rates: 12 and 11 breaks at 50 and 100 Hz, against 2 and 0 (BROAD's
    heading at 95 Hz: 2.47 deg against 1.88)."""
    assert _rest_breaks(Params(), rate) <= 2
    assert _rest_breaks(Params().with_values({"rest.drift_noise": 0.0}), rate) >= 8


def test_the_scale_prior_is_wide_enough_for_an_uncalibrated_consumer_gyroscope(monkeypatch):
    """A handheld consumer part with its zero-rate offsets calibrated (±0.3 deg/s) but not its
    scale (±2 %, an MPU-6050 is specified to ±3 %), at 100 Hz: with the scale prior at its
    default 0.75 % the tilt is about 6 % better than with the 0.5 % of before (four draws,
    mean 0.84 -> 0.79 deg); with the scale states off (the mechanism removed) it is worse still."""
    from dataclasses import replace

    from dcmimu.params import GyrScale
    from dcmimu.simulate import platforms as pf

    monkeypatch.setitem(pf.GRADES, "calibrated", replace(GRADES["consumer"], name="calibrated",
                                                         gyr_offset_max=0.3 * D))

    def mean_incl(params):
        out = []
        for seed in range(4):
            sim = pf.platform_recording("handheld", 100.0, "calibrated", seed=seed)
            out.append(_inclination_rmse(estimate(sim.gyr, sim.acc, t=sim.t, params=params), sim))
        return float(np.mean(out))

    now = mean_incl(Params())
    before = mean_incl(Params(gyr_scale=GyrScale(std=0.005)))
    none = mean_incl(Params(gyr_scale=None))
    assert Params().gyr_scale.std == 0.0075
    assert now < 0.97 * before
    assert before < none


def _still(noise_deg_s, seconds=3.0, rate=100.0, seed=0):
    """Level and still from the first sample, offsets (0.3, -0.2, 0.4) deg/s, white gyroscope
    noise of the given RMS per axis."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    bias = np.radians([0.3, -0.2, 0.4])
    gyr = bias + rng.normal(0, np.radians(noise_deg_s), (t.size, 3))
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.01, (t.size, 3))
    return t, gyr, acc, bias


def test_a_quiet_rest_measures_the_bias_closer_and_a_moving_one_as_before():
    """A still period whose gyroscope shows only noise (0.05 deg/s, under rest.quiet_gyr) gets
    quiet_min of the zero-rate variance: after 3 s the bias is known about 1/sqrt(0.1) as well
    as with bias_r2 alone, and it is closer. One whose gyroscope still moves (0.6 deg/s per axis
    about its low-pass: an engine, a hand) is measured exactly as without the option."""
    off = Params().with_values({"rest.quiet_gyr": 0.0})
    t, g, a, b = _still(0.05)
    q, p = estimate(g, a, t=t), estimate(g, a, t=t, params=off)
    assert np.all(q.bias_std[-1] < 0.45 * p.bias_std[-1])
    assert np.linalg.norm(q.bias[-1] - b) < np.linalg.norm(p.bias[-1] - b)
    t, g, a, b = _still(0.6)
    q, p = estimate(g, a, t=t), estimate(g, a, t=t, params=off)
    assert np.all(p.bias_std[-1] < np.radians(0.5))  # measured at rest (from the prior's 3 deg/s)
    assert np.array_equal(q.bias, p.bias) and np.array_equal(q.quat, p.quat)


def test_a_short_quiet_rest_keeps_the_bias_from_taking_up_the_scale_errors():
    """The simulated consumer handheld (100 Hz, seed 1: 2 s still, then 118 s of motion, gyroscope
    scale errors up to 2 %): with bias_r2 alone the 2 s rest left the bias uncertain by
    0.7 deg/s, and in motion it took up the scale errors (heading drift 5.7 deg/min, bias error
    0.25 deg/s); measured quietly, 0.5 deg/min and 0.11 deg/s."""
    from dcmimu.experiments import recordings as R

    case = R.case_from_simulation("handheld", platform_recording("handheld", 100.0, "consumer", seed=1))
    on = R.score(case, R.dcmimu_estimator(Params())(case))
    off = R.score(case, R.dcmimu_estimator(Params().with_values({"rest.quiet_gyr": 0.0}))(case))
    assert on.yaw_drift < 0.3 * off.yaw_drift and on.bias_error < 0.6 * off.bias_error


@pytest.mark.parametrize("rate", [100.0, 210.0])
def test_motor_vibration_does_not_open_the_bias_hold(rate):
    """A multirotor with three times the simulated motor vibration (no damping: its
    accelerometer sees 4-5 m/s^2 RMS), industrial part, seed 0. Vibration moves the
    accelerometer direction between samples by more than a tilt moves it over a window; the
    estimate of kappa scatters (in flight between -1 and 1.4) and, taken as it is, opens the
    hold, and the bias takes up the thrust. Taken noise_z standard errors low, it stays shut
    (measured at 100 / 210 Hz: bias error after 10 s 0.44 / 0.42 deg/s, yaw change 1.7 / 4.9
    deg; with noise_z 0: 1.38 / 2.80 deg/s, 61 / 63 deg; VQF 2.1.2 0.31 / 0.34, 2.2 / 4.2)."""
    sim = platform_recording("multirotor", rate, "industrial", seed=0, vibration_scale=3.0)
    on = estimate(sim.gyr, sim.acc, t=sim.t)
    off = estimate(sim.gyr, sim.acc, t=sim.t, params=Params().with_values({"bias_hold.noise_z": 0.0}))
    assert _bias_error_after(on, sim, 10.0) < 0.6 < 1.0 < _bias_error_after(off, sim, 10.0)
    from dcmimu.experiments.metrics import error_angles

    def yaw_change(res):
        h = np.degrees(error_angles(res.quat, sim.quat, None, remove_heading="first")["heading_signed"])
        return math.sqrt(np.mean(h ** 2))

    assert yaw_change(on) < 10.0 < 30.0 < yaw_change(off)


def test_a_quiet_accelerometer_keeps_its_follow_estimate():
    """The same bound on an accelerometer with white noise alone (0.02 m/s^2) that follows
    gravity as the sensor rolls back and forth (a hand): the second differences measure that
    noise (the direction moves across itself only: 2/3 of (0.02 / 9.81)^2 per axis), not the
    motion, so kappa stays at about 1 and its standard error is about 0.01."""
    from dcmimu._kernels import layout as L
    from dcmimu.filter import DCMIMU

    rate, n, sigma = 200.0, 4000, 0.02
    rng = np.random.default_rng(5)
    t = np.arange(n) / rate
    ang = 0.6 * np.sin(0.8 * t)  # roll, rad
    gyr = np.column_stack((0.6 * 0.8 * np.cos(0.8 * t), np.zeros(n), np.zeros(n)))
    acc = 9.81 * np.column_stack((np.zeros(n), np.sin(ang), np.cos(ang))) + sigma * rng.standard_normal((n, 3))
    f = DCMIMU()
    for i in range(n):
        f.update(gyr[i], acc[i], 1.0 / rate)
    st = f._st
    assert 0.5 < st[L.I_UNOISE] / (2.0 / 3.0 * (sigma / 9.81) ** 2) < 1.5
    assert 0.98 < st[L.I_KAPN] / st[L.I_TILT2] < 1.02
    sd = math.sqrt(2.0 * st[L.I_UNOISE] * st[L.I_KAPK] / st[L.I_TILT2]) / st[L.I_KAPT]
    assert 0.002 < sd < 0.02


def test_vibration_scale_multiplies_the_vibration_alone():
    """platform_recording(vibration_scale=K): the same draw, the vibration times K (the
    difference to K = 0 scales linearly); negative or non-finite K is refused."""
    s0, s1, s3 = (platform_recording("multirotor", 50.0, "consumer", seed=1, duration_s=20.0, vibration_scale=k)
                  for k in (0.0, 1.0, 3.0))
    assert np.array_equal(s0.quat, s1.quat) and np.array_equal(s0.gyr_bias_true, s3.gyr_bias_true)
    assert np.allclose(s3.acc - s0.acc, 3.0 * (s1.acc - s0.acc), atol=1e-9)
    assert np.allclose(s3.gyr - s0.gyr, 3.0 * (s1.gyr - s0.gyr), atol=1e-12)
    assert np.sqrt(np.mean((s1.acc - s0.acc) ** 2)) > 0.5  # the motors' vibration, m/s^2
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(InputError):
            platform_recording("multirotor", 50.0, vibration_scale=bad)
