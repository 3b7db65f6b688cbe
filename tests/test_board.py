"""The APM 2.6 board code (issue 22 §1): its pure part (src/symquad_board.c: PPM decoder, stick
mapping, arming and failsafe, MPU-6000 sample conversion, gyro calibration) compiled on the host
and checked exhaustively against the datasheet behaviour and a Python model of the rules; the
generator's checks of the sample rate and the loop's worst case; the image in simavr."""
from __future__ import annotations

import ctypes
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symquad import compiled, params as params_mod
from symquad.codegen import avr, generate
from symquad.codegen import targets as targets_mod
from symquad.laws import gains as gains_mod

TGT = targets_mod.get("atmega2560")
P0 = params_mod.load()
G0 = gains_mod.load()
B = generate.board_context(TGT, P0, G0)

HARNESS = r"""
#include <stddef.h>
#include "symquad_board.c"
size_t ppm_size(void) { return sizeof(symquad_ppm); }
size_t arming_size(void) { return sizeof(symquad_arming); }
size_t cal_size(void) { return sizeof(symquad_gyro_cal); }
/* feed n edges; done[i] = the decoder's return on edge i */
void ppm_feed(symquad_ppm *p, const uint32_t *t, int n, uint8_t *done)
{
  int i;
  for (i = 0; i < n; ++i) done[i] = symquad_ppm_edge(p, t[i]);
}
void ppm_frame(const symquad_ppm *p, uint16_t *us, uint8_t *n, uint8_t *seq)
{
  int i;
  for (i = 0; i < (int)SYMQUAD_PPM_MAX_CHANNELS; ++i) us[i] = p->frame_us[i];
  *n = p->frame_n;
  *seq = p->frame_seq;
}
/* one step per row of in: now_us, frame_seq, throttle, yaw, imu_ok, ready, est_error, law_error */
void arming_run(symquad_arming *a, const uint32_t *rows, int n, uint8_t *mode, uint8_t *ev)
{
  int i;
  symquad_board_inputs in;
  for (i = 0; i < n; ++i) {
    const uint32_t *r = rows + 8 * i;
    in.now_us = r[0]; in.frame_seq = (uint8_t)r[1]; in.throttle_us = (uint16_t)r[2];
    in.yaw_us = (uint16_t)r[3]; in.imu_ok = (uint8_t)r[4]; in.ready = (uint8_t)r[5];
    in.est_error = (uint8_t)r[6]; in.law_error = (uint8_t)r[7];
    ev[i] = symquad_arming_update(a, &in);
    mode[i] = a->mode;
  }
}
void mpu_convert_many(const uint8_t *raw, int n, const float *off, float *out)
{
  int i;
  symquad_imu imu;
  for (i = 0; i < n; ++i) {
    int k;
    symquad_mpu_convert(raw + 14 * i, off, &imu);
    for (k = 0; k < 3; ++k) { out[6 * i + k] = imu.gyro[k]; out[6 * i + 3 + k] = imu.accel[k]; }
  }
}
int cal_feed(symquad_gyro_cal *c, const uint8_t *raw, int n, uint8_t *res, float *off)
{
  int i;
  for (i = 0; i < n; ++i) res[i] = symquad_gyro_cal_add(c, raw + 14 * i, off);
  return n;
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("board")
    files = generate.render(P0, G0)
    for name, text in generate.library_sources(files).items():
        (d / name).write_text(text)
    L = compiled.compile_c(HARNESS, d, "board_harness", ("-I", str(d)))
    u8p, u16p, u32p, fp = (ctypes.POINTER(t) for t in (ctypes.c_uint8, ctypes.c_uint16,
                                                        ctypes.c_uint32, ctypes.c_float))
    for f in ("ppm_size", "arming_size", "cal_size"):
        getattr(L, f).restype = ctypes.c_size_t
    L.ppm_feed.argtypes = [ctypes.c_void_p, u32p, ctypes.c_int, u8p]
    L.ppm_frame.argtypes = [ctypes.c_void_p, u16p, u8p, u8p]
    L.symquad_ppm_init.argtypes = [ctypes.c_void_p]
    L.arming_run.argtypes = [ctypes.c_void_p, u32p, ctypes.c_int, u8p, u8p]
    L.symquad_arming_init.argtypes = [ctypes.c_void_p]
    L.mpu_convert_many.argtypes = [u8p, ctypes.c_int, fp, fp]
    L.cal_feed.argtypes = [ctypes.c_void_p, u8p, ctypes.c_int, u8p, fp]
    L.symquad_gyro_cal_start.argtypes = [ctypes.c_void_p]
    L.symquad_rc_sticks.argtypes = [u16p, u16p]
    L.symquad_mpu_read_ok.argtypes = [u8p]
    L.symquad_mpu_read_ok.restype = ctypes.c_uint8
    return L


def ptr(a, t):
    return a.ctypes.data_as(ctypes.POINTER(t))


# ---- PPM ------------------------------------------------------------------------------------

class PPM:
    """The decoder driven edge by edge: returns, per edge, whether a frame was published."""

    def __init__(self, L):
        self.L = L
        self.buf = ctypes.create_string_buffer(L.ppm_size())
        L.symquad_ppm_init(self.buf)

    def feed(self, edges):
        t = np.asarray(edges, dtype=np.uint64).astype(np.uint32)   # the board clock wraps
        done = np.zeros(len(t), np.uint8)
        self.L.ppm_feed(self.buf, ptr(t, ctypes.c_uint32), len(t), ptr(done, ctypes.c_uint8))
        return done

    def frame(self):
        us = np.zeros(B["ppm_max_channels"], np.uint16)
        n, seq = ctypes.c_uint8(), ctypes.c_uint8()
        self.L.ppm_frame(self.buf, ptr(us, ctypes.c_uint16), ctypes.byref(n), ctypes.byref(seq))
        return list(us[:n.value]), seq.value


def train(widths, start=0):
    """Rising-edge times of a pulse train whose rising-to-rising intervals are ``widths``."""
    return list(start + np.cumsum([0] + list(widths)))


SYNC = 2 * 10000                 # a 10 ms sync interval, in 0.5 us ticks
CH = [2 * w for w in (1500, 1200, 1000, 1900, 1500, 1100, 2000, 1700)]


def test_ppm_frames_are_published_on_the_sync_after_them(lib):
    """Two syncs around eight channels publish the eight widths (us, rounded) at the second sync."""
    d = PPM(lib)
    done = d.feed(train([SYNC] + CH + [SYNC] + CH + [SYNC]))
    # edge 0: the first edge; edge 1: the first sync; edges 2..9 channels; 10: sync -> frame
    assert list(np.flatnonzero(done)) == [10, 19]
    assert d.frame() == ([w // 2 for w in CH], 2)


def test_ppm_each_channel_width_decides_the_frame_exactly_at_its_limits(lib):
    """Every width 0..12,000 ticks (0..6 ms) in channel 3 of a valid frame: the frame is published
    iff the width lies in [900, 2100] us (both inclusive); a width above the 4 ms sync limit is a
    sync that cuts the frame (published iff at least 5 channels came before it)."""
    lo, hi, sync = B["ppm_ch_min_ticks"], B["ppm_ch_max_ticks"], B["ppm_sync_ticks"]
    for w in range(0, 12001):
        if w == 0:
            continue
        d = PPM(lib)
        ch = list(CH)
        ch[3] = w
        done = d.feed(train([SYNC] + ch + [SYNC]))
        published = list(np.flatnonzero(done))
        if lo <= w <= hi:
            assert published == [10], w
            assert d.frame()[0][3] == (w + 1) // 2
        elif w > sync:        # a sync after three channels: too few; the rest starts a new frame
            assert published == [], w
        else:
            assert published == [], w


def test_ppm_sync_is_an_interval_above_4_ms(lib):
    """The interval that ends a frame: above 8,000 ticks publishes; 8,000 or less is a channel out of
    range that invalidates the frame; every interval 4,000..24,000 ticks."""
    sync = B["ppm_sync_ticks"]
    assert sync == 8000
    for s in range(4000, 24001, 7):
        for gap in (s, sync, sync + 1):
            d = PPM(lib)
            done = d.feed(train([SYNC] + CH + [gap] + CH + [SYNC]))
            got = list(np.flatnonzero(done))
            if gap > sync:
                assert got == [10, 19], gap
            else:
                assert got == [], gap          # the frame and the one after it: no sync between


def test_ppm_channel_count_between_5_and_12(lib):
    """Frames of 0..16 channels: published iff 5 <= n <= 12, with exactly those channels."""
    for n in range(0, 17):
        ch = [2 * (1000 + 50 * i) for i in range(n)]
        d = PPM(lib)
        done = d.feed(train([SYNC] + ch + [SYNC]))
        if B["ppm_min_channels"] <= n <= B["ppm_max_channels"]:
            assert done.sum() == 1 and d.frame()[0] == [w // 2 for w in ch], n
        else:
            assert done.sum() == 0, n


def test_ppm_before_the_first_sync_nothing_is_published_and_the_clock_may_wrap(lib):
    """Channels before the first sync are a partial frame; a train across the 32-bit wrap of the
    board clock decodes like any other."""
    d = PPM(lib)
    assert d.feed(train(CH + [SYNC] + CH)).sum() == 0
    d = PPM(lib)
    start = 2 ** 32 - 3 * SYNC
    done = d.feed(train([SYNC] + CH + [SYNC] + CH + [SYNC] + CH + [SYNC], start=start))
    assert list(np.flatnonzero(done)) == [10, 19, 28]
    assert d.frame() == ([w // 2 for w in CH], 3)


def ppm_model(widths):
    """Python model of the decoder's rules: the frames it publishes, one per edge (None or list)."""
    out, state, cur = [None], "wait", []          # edge 0: no interval
    lo, hi, sync = B["ppm_ch_min_ticks"], B["ppm_ch_max_ticks"], B["ppm_sync_ticks"]
    for w in widths:
        pub = None
        if w > sync:
            if state == "frame" and len(cur) >= B["ppm_min_channels"]:
                pub = [(x + 1) // 2 for x in cur]
            state, cur = "frame", []
        elif state == "frame":
            if lo <= w <= hi and len(cur) < B["ppm_max_channels"]:
                cur.append(w)
            else:
                state = "bad"
        out.append(pub)
    return out


def test_ppm_random_trains_match_the_model(lib, rng):
    """20,000 random intervals drawn around every limit (channel limits, sync, 0, huge): the
    published frames equal the model's, edge by edge."""
    lo, hi, sync = B["ppm_ch_min_ticks"], B["ppm_ch_max_ticks"], B["ppm_sync_ticks"]
    pool = np.array([1, lo - 1, lo, lo + 1, 3000, hi - 1, hi, hi + 1, sync - 1, sync, sync + 1,
                     2 * sync, 70000, 2 ** 31])
    for trial in range(20):
        kinds = rng.integers(0, 3, 1000)
        w = np.where(kinds == 0, rng.choice(pool, 1000),
                     np.where(kinds == 1, rng.integers(lo, hi + 1, 1000), rng.integers(sync + 1, 3 * sync, 1000)))
        # runs of valid channels so that frames do complete
        d = PPM(lib)
        done = d.feed(train(list(w), start=int(rng.integers(0, 2 ** 32))))
        model = ppm_model(list(w))
        assert [m is not None for m in model] == list(done.astype(bool)), trial
        last = [m for m in model if m is not None]
        if last:
            assert d.frame()[0] == last[-1]


def test_rc_sticks_map_the_channels_and_reverse_pitch_and_yaw(lib):
    frame = np.array([1100, 1200, 1300, 1400, 1500, 0, 0, 0, 0, 0, 0, 0], np.uint16)
    out = np.zeros(4, np.uint16)
    lib.symquad_rc_sticks(ptr(frame, ctypes.c_uint16), ptr(out, ctypes.c_uint16))
    s = P0.get("rc", "ppm_min") + P0.get("rc", "ppm_max")
    # ppm[] = throttle (ch3), roll (ch1), pitch (ch2, reversed), yaw (ch4, reversed)
    assert list(out) == [1300, 1100, s - 1200, s - 1400]


# ---- arming and failsafe ------------------------------------------------------------------------

EV = {name: code for code, name, _text in generate.BOARD_CODES}
LOW, RIGHT, LEFT, MID = 1000, 2000, 1000, 1500
PERIOD = 2500                      # us, 400 Hz


class Arming:
    def __init__(self, L):
        self.L = L
        self.buf = ctypes.create_string_buffer(L.arming_size())
        L.symquad_arming_init(self.buf)

    def run(self, rows):
        r = np.asarray(rows, dtype=np.int64).astype(np.uint32).reshape(-1, 8)
        mode, ev = np.zeros(len(r), np.uint8), np.zeros(len(r), np.uint8)
        self.L.arming_run(self.buf, ptr(np.ascontiguousarray(r), ctypes.c_uint32), len(r),
                          ptr(mode, ctypes.c_uint8), ptr(ev, ctypes.c_uint8))
        return mode, ev


def steps(t0, seconds, thr, yaw, frames=True, imu=1, ready=1, est=0, law=0, seq0=0, frame_every=20000):
    """Rows at 400 Hz from t0 (us) for `seconds`; a new PPM frame every 20 ms when `frames`."""
    n = int(round(seconds * 1e6 / PERIOD))
    rows = []
    for i in range(n):
        t = t0 + i * PERIOD
        seq = (seq0 + (i * PERIOD) // frame_every + 1) % 256 if frames else seq0 % 256
        rows.append([t, seq, thr, yaw, imu, ready, est, law])
    return rows


def first(ev, code):
    hits = np.flatnonzero(ev == code)
    return int(hits[0]) if len(hits) else None


def test_arming_takes_the_gesture_held_2_s_and_disarm_the_opposite_one(lib):
    a = Arming(lib)
    rows = steps(0, 1.0, LOW, MID) + steps(1_000_000, 3.0, LOW, RIGHT, seq0=50)
    mode, ev = a.run(rows)
    i = first(ev, EV["ARMED"])
    # the gesture is first seen at t = 1 s; armed at the first step 2 s later
    assert rows[i][0] == 1_000_000 + 2_000_000
    assert mode[i - 1] == 0 and all(mode[i:] == 1)
    t = rows[-1][0] + PERIOD
    rows2 = steps(t, 1.0, MID, LEFT, seq0=250) + steps(t + 1_000_000, 2.5, LOW, LEFT, seq0=300)
    mode, ev = a.run(rows2)
    j = first(ev, EV["DISARMED"])      # the yaw-left stick with throttle up does not count
    assert rows2[j][0] == t + 1_000_000 + 2_000_000 and all(mode[j:] == 0)


def test_a_broken_gesture_starts_the_2_s_again_and_arming_needs_calibration(lib):
    a = Arming(lib)
    rows = (steps(0, 1.5, LOW, RIGHT) + steps(1_500_000, 0.0025, LOW, MID, seq0=75)
            + steps(1_502_500, 2.5, LOW, RIGHT, seq0=76))
    mode, ev = a.run(rows)
    assert rows[first(ev, EV["ARMED"])][0] == 1_502_500 + 2_000_000
    a = Arming(lib)
    mode, ev = a.run(steps(0, 5.0, LOW, RIGHT, ready=0))
    assert not mode.any() and first(ev, EV["ARMED"]) is None
    a = Arming(lib)                     # throttle above low: no arming
    mode, ev = a.run(steps(0, 5.0, 1101, RIGHT))
    assert not mode.any()


def test_rc_failsafe_half_a_second_after_the_last_frame_then_disarmed(lib):
    a = Arming(lib)
    rows = steps(0, 2.5, LOW, RIGHT) + steps(2_500_000, 1.0, 1500, MID, seq0=125)
    mode, ev = a.run(rows)
    assert mode[-1] == 1
    t = rows[-1][0] + PERIOD
    last_seq = rows[-1][1]
    rows2 = steps(t, 1.0, 1500, MID, frames=False, seq0=last_seq)
    mode, ev = a.run(rows2)
    k = first(ev, EV["FS_RC"])
    # the newest frame was first seen at `seen`; failsafe at the first step more than 0.5 s later
    seen = min(r[0] for r in rows if r[1] == last_seq)
    assert rows2[k][0] - seen > 500_000 and rows2[k][0] - PERIOD - seen <= 500_000
    assert all(mode[k:] == 2) and all(mode[:k] == 1)
    # frames return: failsafe cleared to disarmed, not armed
    t2 = rows2[-1][0] + PERIOD
    mode, ev = a.run(steps(t2, 0.5, 1500, MID, seq0=last_seq + 1))
    assert ev[0] == EV["FS_CLEARED"] and not mode.any()


def test_no_transmitter_at_boot_is_a_failsafe_after_half_a_second(lib):
    a = Arming(lib)
    rows = steps(123, 1.0, 0, 0, frames=False)
    mode, ev = a.run(rows)
    k = first(ev, EV["FS_RC"])
    assert rows[k][0] - 123 > 500_000 and rows[k - 1][0] - 123 <= 500_000


def test_imu_failsafe_is_latched_and_outranks_the_others(lib):
    a = Arming(lib)
    mode, ev = a.run(steps(0, 2.5, LOW, RIGHT))
    assert mode[-1] == 1
    mode, ev = a.run(steps(2_500_000, 0.0025, LOW, MID, imu=0, est=1, law=1, seq0=125))
    assert ev[0] == EV["FS_IMU"] and mode[0] == 2
    mode, ev = a.run(steps(2_502_500, 5.0, LOW, RIGHT, seq0=126))
    assert all(mode == 2) and not ev.any()      # never again, whatever the sticks


@pytest.mark.parametrize("which", ["est", "law"])
def test_estimator_or_law_errors_fail_safe_after_n_consecutive_steps(lib, which):
    n = B["error_steps"]
    assert n == G0.data["control"]["failsafe_error_steps"] == 10
    a = Arming(lib)
    mode, ev = a.run(steps(0, 2.5, LOW, RIGHT))
    t = 2_500_000
    # n - 1 errors, one good step, n - 1 errors: no failsafe
    rows = []
    for k, err in enumerate([1] * (n - 1) + [0] + [1] * (n - 1) + [0]):
        rows += steps(t + k * PERIOD, 0.0025, 1500, MID, seq0=125 + k, **{which: err})
    mode, ev = a.run(rows)
    assert all(mode == 1) and not ev.any()
    t += len(rows) * PERIOD
    rows = []
    for k in range(n + 5):
        rows += steps(t + k * PERIOD, 0.0025, 1500, MID, seq0=200 + k, **{which: 1})
    mode, ev = a.run(rows)
    code = EV["FS_EST"] if which == "est" else EV["FS_LAW"]
    assert first(ev, code) == n - 1 and all(mode[n - 1:] == 2) and all(mode[:n - 1] == 1)


def test_the_state_machine_never_arms_without_the_gesture_on_random_inputs(lib, rng):
    """200,000 random steps whose sticks and sensor flags change now and then (clock jumps, the
    32-bit wrap, frames that stop): every arming follows 2 s of throttle low + yaw right with the
    IMU answering and the gyro calibrated; never armed in a step with an IMU fault, nor after it."""
    n = 200_000
    dt = rng.choice([PERIOD, 1, 600_000], n, p=[0.998, 0.0015, 0.0005])
    t = (2 ** 32 - 10_000_000 + np.cumsum(dt)) % 2 ** 32
    seq = np.cumsum(rng.random(n) < 0.13) % 256
    hold = lambda p, vals: np.asarray(vals)[np.cumsum(rng.random(n) < p) % len(vals)]
    thr = hold(0.001, [LOW, 1100, 1500, 1101, LOW])
    yaw = hold(0.002, [RIGHT, 1900, 1500, LEFT, 1899, 1100])
    ready = (rng.random(n) > 2e-4).astype(int)
    est = (rng.random(n) < 0.02).astype(int)
    law = (rng.random(n) < 0.02).astype(int)
    imu = np.ones(n, int)
    imu[n - 1000] = 0
    rows = np.stack([t, seq, thr, yaw, imu, ready, est, law], axis=1)
    mode, ev = Arming(lib).run(rows)
    armed_at = np.flatnonzero(ev == EV["ARMED"])
    assert len(armed_at) > 3
    for i in armed_at:
        back = i
        while back > 0 and (t[i] - t[back - 1]) % 2 ** 32 < 2_000_000:
            back -= 1
        assert back > 0, i                   # a step 2 s or more before it, in the gesture too
        g = slice(back - 1, i + 1)
        assert (thr[g] <= 1100).all() and (yaw[g] >= 1900).all() and ready[g].all(), i
    assert not (mode[n - 1000:] == 1).any()
    assert set(np.unique(ev)) <= set(EV.values()) | {0}


# ---- MPU-6000 samples --------------------------------------------------------------------------

def raw_bytes(accel, temp, gyro):
    v = np.stack([*accel, temp, *gyro], axis=-1).astype(">i2")
    return np.ascontiguousarray(v).view(np.uint8).reshape(-1, 14)


def test_mpu_conversion_of_every_int16_in_body_axes(lib):
    """Every int16 on every axis (65,536 samples, each axis its own permutation of the values):
    body (x, y, z) = (+sensor y, -sensor x, +sensor z) (target.toml axes), gyro in rad/s at 16.4
    LSB/(deg/s) minus the offsets, accelerometer in m/s^2 at 4,096 LSB/g: bit for bit the float32
    computation."""
    v = np.arange(-32768, 32768, dtype=np.int64)
    cols = [np.roll(v, 9973 * k) for k in range(7)]
    raw = raw_bytes(cols[0:3], cols[3], cols[4:7])
    off = np.array([12.25, -3.5, 100.0], np.float32)
    out = np.zeros((len(v), 6), np.float32)
    lib.mpu_convert_many(ptr(raw, ctypes.c_uint8), len(v), ptr(off, ctypes.c_float), ptr(out, ctypes.c_float))
    gs = np.float32(math.pi / 180.0 / 16.4)
    as_ = np.float32(P0.g / 4096.0)
    g = [np.float32(cols[4 + k]) - off[k] for k in range(3)]
    a = [np.float32(cols[k]) for k in range(3)]
    want_g = [g[1] * gs, -g[0] * gs, g[2] * gs]
    want_a = [a[1] * as_, -a[0] * as_, a[2] * as_]
    for k in range(3):
        assert np.array_equal(out[:, k], want_g[k])
        assert np.array_equal(out[:, 3 + k], want_a[k])


def test_mpu_level_at_rest_reads_plus_g_on_body_z_and_a_roll_rate_on_body_x(lib):
    raw = raw_bytes([[0], [0], [4096]], [0], [[0], [164], [0]])     # sensor y gyro = 10 deg/s
    out = np.zeros(6, np.float32)
    off = np.zeros(3, np.float32)
    lib.mpu_convert_many(ptr(raw, ctypes.c_uint8), 1, ptr(off, ctypes.c_float), ptr(out, ctypes.c_float))
    assert out[5] == pytest.approx(P0.g, rel=1e-6) and out[3] == 0 and out[4] == 0
    assert out[0] == pytest.approx(math.radians(10.0), rel=1e-6) and out[1] == 0 and out[2] == 0


def test_mpu_read_ok_rejects_only_a_silent_bus(lib):
    for raw in (np.zeros(14, np.uint8), np.full(14, 0xFF, np.uint8)):
        assert lib.symquad_mpu_read_ok(ptr(raw, ctypes.c_uint8)) == 0
    for k in range(14):
        for fill, bit in ((0, 1), (0xFF, 0xFE)):
            raw = np.full(14, fill, np.uint8)
            raw[k] = bit
            assert lib.symquad_mpu_read_ok(ptr(raw, ctypes.c_uint8)) == 1


def cal_run(lib, raws):
    c = ctypes.create_string_buffer(lib.cal_size())
    lib.symquad_gyro_cal_start(c)
    raws = np.ascontiguousarray(raws)
    res = np.zeros(len(raws), np.uint8)
    off = np.zeros(6, np.float32)
    lib.cal_feed(c, ptr(raws, ctypes.c_uint8), len(raws), ptr(res, ctypes.c_uint8), ptr(off, ctypes.c_float))
    return res, off


def test_gyro_calibration_takes_the_mean_at_rest_and_refuses_motion(lib, rng):
    n = B["cal_samples"]
    gyro = [rng.integers(b - 24, b + 25, n) for b in (30, -20, 5)]       # spread 48 <= 49 LSB
    acc = [rng.integers(b - 200, b + 201, n) for b in (0, 0, 4096)]      # spread 400 <= 410 LSB
    gyro[0][0], gyro[0][1] = 30 - 24, 30 + 25                            # exactly at the limit
    res, off = cal_run(lib, raw_bytes(acc, np.zeros(n), gyro))
    assert list(res[:-1]) == [0] * (n - 1) and res[-1] == 1
    assert np.allclose(off, [np.mean(g) for g in gyro + acc], rtol=0, atol=1e-3)
    assert B["cal_gyro_spread"] == 49 and B["cal_accel_spread"] == 410
    # one LSB more on a gyro axis, or on an accelerometer axis: refused, started again
    for axis in range(6):
        g2 = [x.copy() for x in gyro]
        a2 = [x.copy() for x in acc]
        k = int(n // 2)
        if axis < 3:
            g2[axis][k] = g2[axis][:k].min() + 49 + 1
        else:
            a2[axis - 3][k] = a2[axis - 3][:k].min() + 410 + 1
        res, _ = cal_run(lib, raw_bytes(a2, np.zeros(n), g2))
        assert res[k] == 2 and 1 not in res[:k], axis


# ---- the image in simavr (no MPU-6000 on the bus) -----------------------------------------------

OCR = {"OCR1A": 0x88, "OCR1B": 0x8A, "OCR4B": 0xAA, "OCR4C": 0xAC}
ICR = {"ICR1": 0x86, "ICR4": 0xA6}


def image_state(elf: Path, cycles: int) -> dict:
    """Registers and the serial buffer of an ELF after ``cycles`` in simavr."""
    io = avr.run_for(elf, cycles, 0x20, 0x100)               # I/O and extended I/O 0x20..0x11F
    reg = lambda a, n=1: int.from_bytes(io[a - 0x20:a - 0x20 + n], "little")
    syms = avr.symbols(elf)
    # a static's symbol: its name, or with a suffix after link-time optimisation (the Arduino build)
    sym = lambda n: next(v for k, v in sorted(syms.items()) if k == n or k.startswith(n + "."))
    addr, size, _ = sym("tx_buf")
    buf = avr.run_for(elf, cycles, addr - 0x800000, size)
    head = avr.run_for(elf, cycles, sym("tx_head")[0] - 0x800000, 1)[0]   # the ring's first lap
    return {"ocr": {k: reg(a, 2) for k, a in OCR.items()}, "icr": {k: reg(a, 2) for k, a in ICR.items()},
            "ddrb": reg(0x24), "portb": reg(0x25), "ddrg": reg(0x33), "portg": reg(0x34),
            "ddrh": avr.run_for(elf, cycles, 0x101, 1)[0], "eimsk": reg(0x3D),
            "serial": buf[:head].decode("ascii", "replace")}


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    d = tmp_path_factory.mktemp("image") / "fw"
    generate.generate(d)
    subprocess.run(["make", "-C", str(d)], capture_output=True, text=True, check=True)
    return d / "build" / "symquad.elf"


def check_never_arms_without_imu(st: dict):
    """No MPU-6000 answers on the SPI bus (WHO_AM_I reads 0): stop pulses on the four outputs,
    400 Hz ESC frames, both chip selects high, the data-ready interrupt left off, and the status
    line of the wrong WHO_AM_I on the serial port.  Fast PWM: a frame of ICR + 1 ticks of 0.5 us,
    a pulse of OCR + 1."""
    assert st["ocr"] == {k: 2 * 1000 - 1 for k in OCR}, st["ocr"]
    assert st["icr"] == {"ICR1": 4999, "ICR4": 4999}
    assert st["ddrb"] & 0x67 == 0x67 and st["portb"] & 0x01            # PB0..2 SPI + CS, PB5/PB6 ESC
    assert st["ddrg"] & 0x02 and st["portg"] & 0x02                    # MS5611 CS held high
    assert st["ddrh"] & 0x30 == 0x30                                   # PH4/PH5 ESC
    assert not st["eimsk"] & 0x40
    assert "symquad E1 IMU: WHO_AM_I is not 0x68" in st["serial"], st["serial"]


def test_the_image_without_an_mpu_never_arms_and_says_why(image):
    check_never_arms_without_imu(image_state(image, 3_200_000))       # 0.2 s: after the IMU's start-up


def test_the_estimator_starts_at_the_tilt_of_the_mean_accelerometer(lib, rng):
    """symquad_tilt_quaternion: for 2,000 random attitudes (tilt up to 80 deg, any heading) the
    accelerometer the MPU-6000 reads at rest (sensor axes) gives a unit quaternion whose R maps
    the measured specific force to +z exactly (roll and pitch of the attitude, within 1e-5),
    with no twist about the vertical; upside down or no gravity: the identity."""
    from symquad import attitude as att
    lib.symquad_tilt_quaternion.argtypes = [ctypes.POINTER(ctypes.c_float)] * 2
    def tilt(acc_sensor):
        a = np.asarray(acc_sensor, np.float32)
        q = np.zeros(4, np.float32)
        lib.symquad_tilt_quaternion(ptr(a, ctypes.c_float), ptr(q, ctypes.c_float))
        return q.astype(float)
    for _ in range(2000):
        phi, theta = rng.uniform(-1.4, 1.4, 2) * np.array([1, 1])
        if np.cos(phi) * np.cos(theta) < np.cos(np.radians(80)):
            continue
        psi = rng.uniform(-np.pi, np.pi)
        R = np.array(att.quaternion_to_rotation(att.euler_to_quaternion(phi, theta, psi)), float)
        f_b = R.T @ np.array([0.0, 0.0, 4096.0])            # LSB at 4096 / g, body axes
        sensor = np.array([-f_b[1], f_b[0], f_b[2]])       # body (x, y, z) = (+sy, -sx, +sz)
        q = tilt(sensor)
        assert abs(np.linalg.norm(q) - 1) < 1e-6 and abs(q[3]) < 1e-7
        Rq = np.array(att.quaternion_to_rotation(q), float)
        assert np.allclose(Rq @ (f_b / 4096.0), [0, 0, 1], atol=1e-5)
    assert list(tilt([0, 0, 0])) == [1, 0, 0, 0]
    assert list(tilt([0, 0, -4096])) == [1, 0, 0, 0]


# ---- the loop's worst case against the control period ------------------------------------------

def test_the_timing_table_is_the_benchmarks_maxima():
    """target.toml [timing]: each law's step maximum is the one of the README's bench_avr section
    (`symquad bench --target avr`, kept current by `python -m dev.report --check`), each estimator's the
    worst codegen/est_bench.py finds now (its vectors and its search: the README's estimators)."""
    from symquad.codegen import est_bench
    from dev import report
    page = Path(__file__).resolve().parent.parent / report.SECTIONS["bench_avr"].page
    sec = report.read_sections(page.read_text(encoding="utf-8"))["bench_avr"]
    rows = {m[1]: int(m[2].replace(",", ""))
            for m in re.finditer(r"^\| (\w+) \| [\d,]+ / [\d,]+ / ([\d,]+) \|", sec, re.M)}
    assert rows == {k: int(v) for k, v in TGT.timing["law_step_max"].items()}
    est = est_bench.run()
    assert {k: v["worst_cycles"] for k, v in est["estimators"].items()} == \
        {k: int(v) for k, v in TGT.timing["estimator_update_max"].items()}


def test_the_shipped_defaults_fit_and_a_faster_rate_is_refused_with_the_rate_allowed():
    c = generate.loop_cycles(TGT, P0, G0, generate.EXAMPLE_LAW)
    assert c["total"] == (TGT.timing["law_step_max"]["bs_quat"] + TGT.timing["estimator_update_max"]["mahony"]
                          + TGT.timing["board_io_max"])
    assert c["total"] <= TGT.f_cpu / G0.rate_hz
    generate.validate(P0, G0)                                         # 250 Hz: accepted
    allowed = int(TGT.f_cpu // c["total"])
    faster = [r for r in (320, 400, 500, 1000) if r > allowed]          # MPU rates above what fits
    assert faster and G0.rate_hz <= allowed
    for rate in faster:
        with pytest.raises(generate.GenerateError) as e:
            generate.validate(P0, G0.replace("control", rate_hz=rate))
        msg = str(e.value)
        assert "\n" not in msg and msg.endswith(f"this loop allows at most {allowed} Hz"), msg
    # another example law: its own figure (afibs_euler + mahony + board I/O, the slowest loop),
    # refused at the first MPU rate whose period it exceeds
    t = TGT.timing
    loop = t["law_step_max"]["afibs_euler"] + t["estimator_update_max"]["mahony"] + t["board_io_max"]
    rate = next(r for r in (250, 320, 400, 500, 1000) if loop > TGT.f_cpu / r)
    assert loop > c["total"] and rate <= allowed
    with pytest.raises(generate.GenerateError,
                       match=rf"afibs_euler {t['law_step_max']['afibs_euler']:,} \(measured\) \+ mahony "
                             rf"{t['estimator_update_max']['mahony']:,}"):
        generate.validate(P0, G0.replace("control", rate_hz=rate), example_law="afibs_euler")


def test_a_rate_the_mpu_cannot_sample_is_refused_naming_the_rates_it_can():
    with pytest.raises(generate.GenerateError) as e:
        generate.validate(P0, G0.replace("control", rate_hz=300))
    msg = str(e.value)
    assert "the MPU-6000 cannot sample at this rate with DLPF_CFG = 0" in msg and " 250, " in msg
    assert B["smplrt_div"] == 31 and B["internal_hz"] == 8000       # 8 kHz / 32 = 250 Hz


def test_failsafe_error_steps_is_a_whole_number_in_the_gains_file(tmp_path):
    from symquad.params import ParamError
    text = gains_mod.DEFAULT_PATH.read_text()
    for bad in ("0", "2.5", "70000"):
        f = tmp_path / "g.toml"
        f.write_text(text.replace("failsafe_error_steps = 10", f"failsafe_error_steps = {bad}"))
        with pytest.raises(ParamError, match="control.failsafe_error_steps"):
            gains_mod.load(f)
    f.write_text(text.replace("failsafe_error_steps = 10", "failsafe_error_steps = 3"))
    assert generate.board_context(TGT, P0, gains_mod.load(f))["error_steps"] == 3
