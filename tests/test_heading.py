"""The heading filter (dcmimu.heading): absolute heading from a magnetometer, on simulated
recordings with known truth and on BROAD's magnetic trial."""

import dataclasses
import math

import numpy as np
import pytest

from dcmimu import DCMIMU, InputError, estimate
from dcmimu import heading as H
from dcmimu._kernels import heading as HK
from dcmimu.experiments.metrics import error_angles, rmse
from dcmimu.orientation import quat_about_z, quat_mul
from dcmimu.simulate import platform_recording
from dcmimu.simulate.magnetic import AttachedMagnet, StationaryMagnet, measure_mag

from conftest import broad_trial


def turned(sim, yaw_rad=0.9):
    """The same recording with the room turned about the vertical: the sensor starts facing
    yaw_rad, not east (the gyroscope and accelerometer read the same)."""
    truth = dataclasses.replace(sim.truth, quat=quat_mul(quat_about_z(yaw_rad), sim.truth.quat))
    return dataclasses.replace(sim, truth=truth)


@pytest.fixture(scope="module")
def hand():
    """A handheld recording (industrial grade, 100 Hz, 120 s) and its clean magnetometer."""
    sim = turned(platform_recording("handheld", 100.0, "industrial", seed=1))
    return sim, measure_mag(sim.truth, seed=2)


def heading_err_deg(res, sim):
    return np.degrees(error_angles(res.quat, sim.quat[:len(res.quat)], None, "none")["heading"])


def test_the_magnetometer_never_touches_tilt_or_bias(hand):
    sim, mr = hand
    a = estimate(sim.gyr, sim.acc, t=sim.t)
    b = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    for name in ("roll", "pitch", "bias", "dcm", "bias_std", "acc_ng"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # BROAD's inclination error, per sample (rad; its arccos near 1 magnifies rounding) and as RMSE (deg)
    ia = error_angles(a.quat, sim.quat, None, "first")["inclination"]
    ib = error_angles(b.quat, sim.quat, None, "none")["inclination"]
    assert np.max(np.abs(ia - ib)) < 1e-9
    assert abs(rmse(a.quat, sim.quat).inclination - rmse(b.quat, sim.quat, remove_heading="none").inclination) < 1e-9


def test_absolute_heading_on_a_clean_field(hand):
    sim, mr = hand
    res = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    e = heading_err_deg(res, sim)
    assert np.sqrt(np.mean(e[sim.t > 10] ** 2)) < 0.5       # no offset removed: absolute
    without = estimate(sim.gyr, sim.acc, t=sim.t)
    assert np.sqrt(np.mean(heading_err_deg(without, sim)[sim.t > 10] ** 2)) > 20  # relative yaw starts at 0
    assert (res.mag_status == H.MAG_USED).mean() > 0.95
    assert res.heading_std.shape == (len(sim.t),) and np.all(res.heading_std > 0)
    # yaw is the quaternion's yaw
    from dcmimu.orientation import euler_from_quat
    d = np.angle(np.exp(1j * (euler_from_quat(res.quat)[:, 2] - res.yaw)))
    assert np.max(np.abs(d)) < 1e-9


def test_declination_turns_the_heading_by_exactly_that(hand):
    sim, mr = hand
    a = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    b = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(declination=math.radians(7.0)))
    d = np.degrees(np.angle(np.exp(1j * (a.yaw - b.yaw))))
    np.testing.assert_allclose(d, 7.0, atol=1e-9)


def test_streaming_equals_batch_with_a_slower_magnetometer(hand):
    sim, _ = hand
    mr = measure_mag(sim.truth, every=4, seed=3)  # a 25 Hz magnetometer beside a 100 Hz IMU
    n = 3000
    res = estimate(sim.gyr[:n], sim.acc[:n], t=sim.t[:n], mag=mr.mag[:n])
    f = DCMIMU()
    q = np.empty((n, 4))
    st = np.empty(n)
    for k in range(n):
        m = mr.mag[k]
        f.update(sim.gyr[k], sim.acc[k], res.dt[k], None if np.isnan(m[0]) else m)
        q[k] = f.quat
        st[k] = f.heading_std
    np.testing.assert_array_equal(q, res.quat)
    np.testing.assert_array_equal(st, res.heading_std)
    assert (res.mag_status == H.MAG_MISSING).mean() > 0.7
    assert np.sqrt(np.mean(heading_err_deg(res, sim)[1000:n] ** 2)) < 0.6


def test_the_covariance_stays_symmetric_and_positive(hand):
    sim, mr = hand
    r = estimate(sim.gyr, sim.acc, t=sim.t)
    hr = H.run(r.quat, mr.mag, r.dt, H.HeadingParams(rate_std=0.01, hard_iron_std_rel=0.02,
                                                     hard_iron_noise_rel=1e-3))
    P = hr.state[HK.J_P:HK.J_P + 25].reshape(5, 5)
    np.testing.assert_allclose(P, P.T, atol=1e-15)
    assert np.linalg.eigvalsh(P).min() > 0


def _magnet_pass(sim, **kw):
    s = sim.t[-1] / 3
    mr = measure_mag(sim.truth, disturbances=[StationaryMagnet(s, 30.0)], seed=2)
    res = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(**kw))
    e = heading_err_deg(res, sim)
    during = (sim.t >= s) & (sim.t <= s + 30)
    after = sim.t >= s + 40
    return e[during].max(), e[after].max(), res


def test_a_magnet_passed_is_rejected_and_the_heading_comes_back(hand):
    sim, _ = hand
    during, after, res = _magnet_pass(sim)
    assert during < 2.0          # measured 1.87 (VQF 2.1.2 on the same run: 10.4)
    assert after < 1.0           # measured 0.35 (VQF: 2.8)
    assert (res.mag_status == H.MAG_DISTURBED).any()
    # mutations: without the disturbance tests the magnet drags the heading along; without
    # the rollback and the settling its first and last seconds do
    during_off, _, _ = _magnet_pass(sim, norm_tol=1e6, dip_tol=math.pi, gate=0.0)
    assert during_off > 5 * during
    during_nr, _, _ = _magnet_pass(sim, rollback_s=0.0)
    during_ns, after_ns, _ = _magnet_pass(sim, settle_s=0.0)
    assert during_nr > during + 0.4 and after_ns > after + 0.3


def test_a_magnet_attached_becomes_hard_iron():
    sim = turned(platform_recording("handheld", 100.0, "industrial", seed=1))
    s = sim.t[-1] / 3
    mr = measure_mag(sim.truth, disturbances=[AttachedMagnet(s, s + 30)], seed=2)
    res = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    assert (res.mag_status == H.MAG_HARD_IRON).sum() >= 2     # taken on, and off again
    e = heading_err_deg(res, sim)
    assert e[(sim.t > s + 5) & (sim.t < s + 30)].max() < 1.0
    # mutation: without the hard-iron candidate (and the self-calibration) the magnet's 30 s are all disturbed
    off = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(candidate_turn=0.0, self_cal_s=0.0))
    inside = (sim.t > s + 5) & (sim.t < s + 30)
    assert (off.mag_status[inside] == H.MAG_DISTURBED).mean() > 0.9
    assert (res.mag_status[inside] == H.MAG_USED).mean() > 0.9


def _after_a_gap(sim, mr, **kw):
    """The heading filter fed a relative yaw that drifts by 25° while the magnetometer is out
    for 60 s (a gyroscope left alone), errors in degrees. (At 18°, the innovation gate's edge,
    about as many samples pass the gate as fail, and whether the recovery or the plain
    updates bring the heading back turns on the last bits of the input.)"""
    r = estimate(sim.gyr, sim.acc, t=sim.t)
    drift = np.radians(25.0) * np.clip((sim.t - 30) / 60, 0, 1)
    q_rel = quat_mul(quat_about_z(drift), r.quat)
    mag = mr.mag.copy()
    mag[(sim.t > 30) & (sim.t < 90)] = np.nan
    hr = H.run(q_rel, mag, r.dt, H.HeadingParams(**kw))
    return np.degrees(error_angles(hr.quat, sim.quat, None, "none")["heading"])


def test_heading_recovers_after_a_long_gap_with_a_drifting_gyroscope(hand):
    sim, mr = hand
    e = _after_a_gap(sim, mr)
    assert e[(sim.t > 85) & (sim.t < 90)].max() > 15   # the gyroscope drifted while alone
    assert e[sim.t > 100].max() < 1.0                  # and within 10 s the magnetometer brought it back
    # mutation: without the recovery only the samples that slip through the gate pull the
    # heading back, with the filter's slow time constant
    slow = _after_a_gap(sim, mr, recover=False)
    assert slow[(sim.t > 100) & (sim.t < 101)].min() > 1.2   # measured 24.8


def test_the_smoother_fills_a_disturbance_from_both_sides(hand):
    sim, _ = hand
    s = sim.t[-1] / 3
    mr = measure_mag(sim.truth, disturbances=[StationaryMagnet(s, 30.0)], seed=2)
    fw = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    sm = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, smooth=True)
    ef, es = heading_err_deg(fw, sim), heading_err_deg(sm, sim)
    during = (sim.t >= s) & (sim.t <= s + 30)
    assert es[during].max() < 0.5 and es[during].max() < ef[during].max() / 3   # measured 0.22 and 1.87
    np.testing.assert_array_equal(sm.roll, estimate(sim.gyr, sim.acc, t=sim.t, smooth=True).roll)


def test_bad_magnetometer_input_is_refused_in_one_line(hand):
    sim, mr = hand
    with pytest.raises(InputError, match="one row per IMU sample"):
        estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag[:-5])
    with pytest.raises(InputError, match="N×3"):
        estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag[:, :2])
    with pytest.raises(InputError, match="no finite"):
        estimate(sim.gyr, sim.acc, t=sim.t, mag=np.full_like(mr.mag, np.nan))
    with pytest.raises(InputError, match="no mag"):
        estimate(sim.gyr, sim.acc, t=sim.t, heading=H.HeadingParams())
    with pytest.raises(InputError, match="declination"):
        H.HeadingParams(declination=7.0)
    with pytest.raises(InputError, match="noise_rel"):
        H.HeadingParams(noise_rel=0.0)
    with pytest.raises(InputError, match="mag"):
        DCMIMU().update([0, 0, 0], [0, 0, 9.8], 0.01, mag=[1, 2])


def test_parts_continue_exactly(hand):
    sim, mr = hand
    whole = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    k = 4000
    a = estimate(sim.gyr[:k], sim.acc[:k], t=sim.t[:k], mag=mr.mag[:k])
    b = estimate(sim.gyr[k:], sim.acc[k:], t=sim.t[k:], mag=mr.mag[k:], state=a.state)
    np.testing.assert_array_equal(np.vstack([a.quat, b.quat]), whole.quat)
    with pytest.raises(InputError, match="pass mag"):
        estimate(sim.gyr[k:], sim.acc[k:], t=sim.t[k:], state=a.state)


def test_broad_attached_magnet_trial():
    g, a, rate, q, mv = broad_trial("32_disturbed_attached_magnet_1cm")
    import h5py
    from conftest import BROAD
    with h5py.File(BROAD / "32_disturbed_attached_magnet_1cm.hdf5") as f:
        m = f["imu_mag"][:]
    res = estimate(g, a, rate=rate, mag=m)
    e = rmse(res.quat, q, mv, remove_heading="none")
    assert e.total < 2.0        # measured 1.42; VQF 2.1.2 9D online 7.67
    assert (res.mag_status == H.MAG_HARD_IRON).sum() >= 2


def test_disturbance_margins_mark_the_edges_of_long_disturbances_only():
    dt = np.full(100, 0.1)
    st = np.zeros(100, dtype=np.int8)
    st[40:75] = H.MAG_DISTURBED         # 3.4 s: long enough
    st[50:55] = H.MAG_MISSING           # a slower magnetometer does not break it
    st[85:88] = H.MAG_DISTURBED         # 0.2 s: too short
    m = H.disturbance_margins(st, dt, before_s=0.95, after_s=0.45)
    assert np.flatnonzero(m).tolist() == list(range(31, 40)) + list(range(75, 79))


def test_a_magnetometer_never_calibrated_calibrates_itself():
    """30 µT of hard iron nobody removed: the first sample's field is taken as the reference,
    so every turn looks disturbed; the joint fit of field and hard iron over a window of turns
    finds it and the heading is right from then on."""
    sim = turned(platform_recording("handheld", 100.0, "industrial", seed=1))
    mr = measure_mag(sim.truth, hard_iron=(30.0, -20.0, 25.0), seed=2)
    res = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    k = np.flatnonzero(res.mag_status == H.MAG_HARD_IRON)
    assert k.size >= 1 and sim.t[k[0]] < 30.0
    e = heading_err_deg(res, sim)
    assert e[sim.t > sim.t[k[0]] + 1.0].max() < 0.6
    hr = H.run(estimate(sim.gyr, sim.acc, t=sim.t).quat, mr.mag, res.dt)
    np.testing.assert_allclose(hr.state[HK.J_X + HK.XH:HK.J_X + HK.XH + 3], (30.0, -20.0, 25.0), atol=1.0)
    # mutation: without the self-calibration the heading stays off
    off = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(self_cal_s=0.0))
    assert np.sqrt(np.mean(heading_err_deg(off, sim)[sim.t > 30] ** 2)) > 10.0


def test_a_lasting_new_field_is_taken_over_only_when_asked(hand):
    """Steel under the floor for 60 s: off by default the field is left out the whole time
    (the gyroscope carries the heading); with new_field_s it becomes the reference after that
    long, and the samples are used again."""
    from dcmimu.simulate.magnetic import FerrousFloor

    sim, _ = hand
    mr = measure_mag(sim.truth, disturbances=[FerrousFloor(30.0, 90.0)], seed=2)
    inside = (sim.t > 60) & (sim.t < 90)
    default = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    assert not (default.mag_status == H.MAG_NEW_FIELD).any()
    assert (default.mag_status[inside] == H.MAG_DISTURBED).mean() > 0.9
    taken = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(new_field_s=20.0))
    k = np.flatnonzero(taken.mag_status == H.MAG_NEW_FIELD)
    assert k.size >= 1 and 49.0 <= sim.t[k[0]] <= 60.0    # 20 s after the floor began (and again after it ends)
    assert (taken.mag_status[inside] == H.MAG_USED).mean() > 0.9
    assert heading_err_deg(taken, sim)[inside].max() < 2.0   # the heading it carried into the new field


def test_the_drift_rate_state_learns_what_the_gyroscope_leaves_about_the_vertical(hand):
    sim, mr = hand
    r = estimate(sim.gyr, sim.acc, t=sim.t)
    rate = math.radians(0.2)                       # a relative yaw drifting at 0.2 deg/s
    q_rel = quat_mul(quat_about_z(rate * sim.t), r.quat)
    on = H.run(q_rel, mr.mag, r.dt, H.HeadingParams(rate_std=0.01))
    off = H.run(q_rel, mr.mag, r.dt)
    beta = on.state[HK.J_X + HK.XB]
    assert abs(beta + rate) < 0.2 * rate           # delta turns back what the relative yaw drifts
    late = sim.t > 60
    e_on = np.degrees(error_angles(on.quat, sim.quat, None, "none")["heading"])[late]
    e_off = np.degrees(error_angles(off.quat, sim.quat, None, "none")["heading"])[late]
    assert np.sqrt(np.mean(e_on ** 2)) < 0.5 * np.sqrt(np.mean(e_off ** 2))


def test_a_start_beside_a_magnet_is_undone_once_the_true_field_holds(hand):
    """The reference is taken from the first sample, next to a magnet that the sensor then
    leaves: the true field is 'disturbed' from then on. Once it has held through turns three
    times as long as the first reference was ever confirmed, it becomes the reference."""
    sim, _ = hand
    mr = measure_mag(sim.truth, disturbances=[StationaryMagnet(-12.5, 25.0, 40.0)], seed=2)
    res = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    e = heading_err_deg(res, sim)
    k = np.flatnonzero(res.mag_status == H.MAG_NEW_FIELD)
    assert k.size == 1 and sim.t[k[0]] < 60.0
    assert e[sim.t < 10].min() > 20.0 and e[sim.t > sim.t[k[0]] + 1].max() < 1.0
    stuck = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag, heading=H.HeadingParams(rehome=False))
    assert heading_err_deg(stuck, sim)[sim.t > 60].min() > 20.0      # mutation: it never gets out


def test_a_gap_in_the_log_finds_the_heading_again(hand):
    """2 s cut out while the hand turns (184 deg in those 2 s): the DCM filter does not turn the
    yaw across the gap (Params.gap_s), so the heading offset is unknown after it; it is found
    again from the first field sample that fits the reference (measured 4.6 deg at once, the
    tilt still settling, 0.7 after 10 s). Without (HeadingParams.gap_s 0) the field is taken
    for a disturbance and the heading stays 177 deg off."""
    sim, mr = hand
    q = sim.quat
    yaw = np.unwrap(np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)))
    i = 2000 + int(np.argmax(np.abs(yaw[2200:9200] - yaw[2000:9000])))
    assert abs(yaw[i + 200] - yaw[i]) > np.radians(90.0)
    keep = np.r_[0:i, i + 200:len(sim.t)]
    t = sim.t[keep]
    after = t - sim.t[i + 200]

    def err(**kw):
        with pytest.warns(Warning, match="gap"):
            r = estimate(sim.gyr[keep], sim.acc[keep], t=t, mag=mr.mag[keep], heading=H.HeadingParams(**kw))
        return np.degrees(error_angles(r.quat, sim.quat[keep], None, "none")["heading"]), r

    e, r = err()
    assert e[(after >= 0) & (after < 10)].max() < 8.0 and e[(after > 10) & (after < 40)].max() < 1.5
    assert (r.mag_status[i:i + 100] == 0).all()  # used from the sample after the gap on
    off, _ = err(gap_s=0.0)
    assert off[(after > 10) & (after < 40)].min() > 90.0


def test_a_run_of_skipped_gyroscope_samples_is_a_gap_for_the_heading_too(hand):
    """The same 2 s of the turn, now as rows whose gyroscope is missing (NaN; the magnetometer
    too), in a batch, smoothed and streamed: the DCM filter skips them and integrates the
    next sample over gap_s only, and the heading filter is given that sample's period as the
    DCM filter took it (periods_taken), so it finds the offset again (measured 4.6 deg at
    once, 0.7 after 10 s; smoothed 0.6). Given each row's own period it saw no gap and stayed
    177 deg off (smoothed: 62 deg in the 10 s after)."""
    sim, mr = hand
    q = sim.quat
    yaw = np.unwrap(np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)))
    i = 2000 + int(np.argmax(np.abs(yaw[2200:9200] - yaw[2000:9000])))
    g, m = sim.gyr.copy(), mr.mag.copy()
    g[i:i + 200] = np.nan
    m[i:i + 200] = np.nan
    after = sim.t - sim.t[i + 200]
    soon, later = (after >= 0) & (after < 10), (after > 10) & (after < 40)

    def err(q_est):
        return np.degrees(error_angles(q_est, sim.quat, None, "none")["heading"])

    fw = estimate(g, sim.acc, t=sim.t, mag=m)
    assert (fw.status[i:i + 200] == 2).all() and fw.status[i + 200] == 3
    e = err(fw.quat)
    assert e[soon].max() < 8.0 and e[later].max() < 1.5
    es = err(estimate(g, sim.acc, t=sim.t, mag=m, smooth=True).quat)
    assert es[soon].max() < 2.0 and es[later].max() < 1.0
    f = DCMIMU()
    qs = np.empty_like(sim.quat)
    for k in range(len(sim.t)):
        f.update(g[k], sim.acc[k], float(fw.dt[k]), mag=m[k])
        qs[k] = f.quat
    np.testing.assert_allclose(qs, fw.quat, atol=1e-9)
    # mutation: the heading filter given each row's own period
    own = H.run(estimate(g, sim.acc, t=sim.t).quat, m, fw.dt)
    assert err(own.quat)[later].min() > 90.0


def test_periods_taken_carry_the_skipped_time_to_the_next_sample_taken():
    h = np.array([0.01, 0.02, 0.03, 0.04, 0.05, 0.06])
    status = np.array([2, 0, 2, 2, 1, 2], dtype=np.int8)
    np.testing.assert_allclose(H.periods_taken(h, status, pend=0.5),
                               [0.01, 0.53, 0.03, 0.04, 0.12, 0.06])


def test_a_skipped_run_across_two_parts_is_one_gap(hand):
    """A recording run in two parts (``state=``) whose run of skipped gyroscope samples ends
    just after the split (2 s before it, 0.1 s after): the time carried over in the state is
    counted, so the parts give what the whole does (mutation: without it, the second part's
    heading filter saw a 0.1 s step and no gap: 0.15 apart in the quaternion)."""
    sim, mr = hand
    g, m = sim.gyr.copy(), mr.mag.copy()
    g[2800:3010] = np.nan
    m[2800:3010] = np.nan
    whole = estimate(g, sim.acc, t=sim.t, mag=m)
    a = estimate(g[:3000], sim.acc[:3000], t=sim.t[:3000], mag=m[:3000])
    b = estimate(g[3000:], sim.acc[3000:], t=sim.t[3000:], mag=m[3000:], state=a.state)
    np.testing.assert_allclose(np.vstack([a.quat, b.quat]), whole.quat, atol=1e-12)
