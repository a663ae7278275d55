#!/usr/bin/env python3
"""Writes the seeds of the input-path harnesses (fuzz/seeds/fuzz_estimator_input, fuzz/seeds/fuzz_estimators) in
their byte formats (fuzz_estimator_input.cpp, fuzz_estimators.cpp, input_events.h): a short walk with ground truth,
TOA epochs consistent with one position and an IMU at rest (200 Hz; 40 Hz for
fuzz_estimators), and the same ending in a range stamped beyond any
flight. Run it again when a harness' format changes."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
STATIONS = {1: (-5, -5, 1), 2: (5, -5, 3), 3: (5, 5, 1.5), 4: (-5, 5, 4), 5: (0, 0, 6)}
TRUTH = (0.5, -0.5, 1.2)


def num(v, scale):
    """Bytes::number: kind 2, scale * int16 / 32768."""
    i = max(-32768, min(32767, int(round(v / scale * 32768))))
    return bytes([2]) + struct.pack('<h', i)


def raw(v):
    """Bytes::number: kind 0, any double."""
    return bytes([0]) + struct.pack('<d', v)


def walk(seconds, step_s, toa_every, gt_every, ids):
    out = bytearray()
    # ground truth at t = step (op 3), then IMU (op 15) and TOA epochs (op 0) of ranges consistent with TRUTH
    out += bytes([3, 0]) + num(TRUTH[0], 5) + num(TRUTH[1], 5) + num(TRUTH[2] - 1, 2) + num(0, 1) * 4
    for k in range(int(seconds / step_s)):
        if k % toa_every == 0:
            out += bytes([0, 240, len(ids)])  # stamp unchanged (240): at the IMU sample before
            for bs in ids:
                out += bytes([bs, 0x20]) + num(0.02, 0.3) + num(0.1, 1)
        if k % gt_every == gt_every // 2:
            out += bytes([3, 240]) + num(TRUTH[0], 5) + num(TRUTH[1], 5) + num(TRUTH[2] - 1, 2) + num(0, 1) * 4
        out += bytes([6, 0])  # the previous sample's values (at rest)
    return bytes(out)


def beyond():
    # a TOA epoch stamped beyond any flight (a finite stamp whose epoch index does not fit an integer)
    return bytes([0, 255]) + raw(1e300) + bytes([1, 1, 0x00]) + num(1.0, 10) + num(0.1, 1)


def write(harness, name, data):
    d = os.path.join(HERE, 'seeds', harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), 'wb') as f:
        f.write(data)


# fuzz_estimator_input: the parameter bytes (0: every default, ground_truth mode), the recorder's script (0:
# ordinary updates), the truth of consistent ranges, then the events.
config = bytes(8) + bytes(8) + bytes(2) + bytes(13) + num(TRUTH[0], 4) + num(TRUTH[1], 4) + num(TRUTH[2] - 1, 1)
w = walk(1.5, 0.005, 40, 10, [1, 2, 3, 4, 5])
write('fuzz_estimator_input', 'walk', config + w)
write('fuzz_estimator_input', 'range_beyond_any_flight', config + w + beyond())
# fuzz_estimators: the estimator (0: graph), its options, the run's (0: ground truth, one epoch), the events.
w = walk(0.6, 0.025, 8, 1, [1, 2, 3, 4])
for i, est in enumerate(['graph', 'eskf', 'pf', 'multilateration']):
    write('fuzz_estimators', 'walk_' + est, bytes([i, 0, 0, 6]) + w)
write('fuzz_estimators', 'range_beyond_any_flight', bytes([0, 0, 0, 6]) + w + beyond())
