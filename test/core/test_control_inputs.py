"""Input validation before the policy (exact.control.inputs): every bad joint state or image gets one reason of the
fixed set, good ones come out in the policy's form, and random garbage never raises anything else."""

from __future__ import annotations

from array import array
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from exact.constants import JOINT_NAMES
from exact.control.inputs import REASONS, InputRefused, RefusalLog, check_image, check_joints, decode_checked

Q = [0.1, 0.2, 1.3, 0.5]


def raw(a: np.ndarray, encoding: str = 'rgb8', **kw) -> SimpleNamespace:
    """A duck-typed sensor_msgs/Image of array ``a`` (H x W x C uint8); data as rclpy holds it (array('B'))."""
    h, w = a.shape[:2] if a.ndim >= 2 else (0, 0)
    fields = dict(height=h, width=w, encoding=encoding, step=a[0].nbytes if a.size else 0, data=array('B', a.tobytes()))
    return SimpleNamespace(**{**fields, **kw})


def compressed(data: bytes, fmt: str = 'png') -> SimpleNamespace:
    return SimpleNamespace(format=fmt, data=array('B', data))


def png(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode('.png', cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert ok
    return buf.tobytes()


def reason_of(fn, *args, **kwargs) -> str:
    with pytest.raises(InputRefused) as info:
        fn(*args, **kwargs)
    assert info.value.reason in REASONS and info.value.detail
    return info.value.reason


# ---------------------------------------------------------------------------------------------------------------
# joints

def test_joints_in_order_reordered_or_with_other_joints():
    assert check_joints(JOINT_NAMES, Q).tolist() == Q
    names = ['bucket', 'stick', 'swing', 'boom']
    assert check_joints(names, [0.5, 1.3, 0.1, 0.2]).tolist() == Q
    assert check_joints(['cab', *JOINT_NAMES], [9.0, *Q]).tolist() == Q  # a joint the policy does not use
    assert check_joints(JOINT_NAMES, np.array(Q, dtype=np.float32)).dtype == np.float64


@pytest.mark.parametrize('names, positions, reason', [
    (JOINT_NAMES, [float('nan'), 0.2, 1.3, 0.5], 'joints_non_finite'),
    (JOINT_NAMES, [0.1, 0.2, float('inf'), 0.5], 'joints_non_finite'),
    (JOINT_NAMES, [0.1, 0.2, 1.3, -float('inf')], 'joints_non_finite'),
    (JOINT_NAMES, [0.1, 0.2, 1.3], 'joints_count'),
    (JOINT_NAMES, [0.1, 0.2, 1.3, 0.5, 0.7], 'joints_count'),
    (['boom', 'swing', 'stick', 'bucket'], [], 'joints_count'),  # names reordered, no positions
    (JOINT_NAMES, [], 'joints_count'),
    ([], Q, 'joints_names'),
    ([], [], 'joints_names'),
    (['swing', 'boom', 'stick'], Q[:3], 'joints_names'),
    (['swing', 'boom', 'stick', 'stick', 'bucket'], [0.1, 0.2, 1.3, 1.3, 0.5], 'joints_names'),
    (['Swing', 'boom', 'stick', 'bucket'], Q, 'joints_names'),
    (JOINT_NAMES, ['a', 'b', 'c', 'd'], 'joints_count'),
])
def test_bad_joint_states_get_their_reason(names, positions, reason):
    assert reason_of(check_joints, names, positions) == reason


def test_a_non_finite_position_of_another_joint_is_not_used():
    assert check_joints([*JOINT_NAMES, 'cab'], [*Q, float('nan')]).tolist() == Q


def test_random_joint_states_are_accepted_or_refused_with_a_reason():
    rng = np.random.default_rng(12)
    pool = [*JOINT_NAMES, 'cab', 'track_l', '', 'SWING']
    specials = [np.nan, np.inf, -np.inf, 1e308, -0.0, 0.0]
    seen = set()
    for _ in range(3000):
        names = [pool[i] for i in rng.integers(0, len(pool), rng.integers(0, 8))]
        if rng.random() < 0.3:  # often a valid set of names, shuffled
            names = list(rng.permutation(JOINT_NAMES)) + names[:rng.integers(0, 2)]
        n = len(names) + int(rng.choice([0, 0, 0, -1, 1, -len(names)]))
        positions = rng.normal(0, 3, max(n, 0))
        if len(positions) and rng.random() < 0.3:
            positions[rng.integers(0, len(positions))] = specials[rng.integers(0, len(specials))]
        try:
            q = check_joints(names, positions.tolist())
        except InputRefused as exc:
            assert exc.reason in REASONS and exc.reason.startswith('joints_')
            seen.add(exc.reason)
            continue
        seen.add('ok')
        assert q.shape == (4,) and q.dtype == np.float64 and np.all(np.isfinite(q))
        assert q.tolist() == [positions[names.index(j)] for j in JOINT_NAMES]
    assert seen == {'ok', 'joints_names', 'joints_count', 'joints_non_finite'}


# ---------------------------------------------------------------------------------------------------------------
# images

def test_good_images_pass_as_they_are():
    rgb = np.random.default_rng(0).integers(0, 255, (32, 48, 3), dtype=np.uint8)
    assert check_image(rgb, 32, 48) is rgb
    assert np.array_equal(decode_checked(raw(rgb), 32, 48), rgb)
    assert np.array_equal(decode_checked(raw(rgb[..., ::-1].copy(), 'bgr8'), 32, 48), rgb)
    assert np.array_equal(decode_checked(compressed(png(rgb)), 32, 48), rgb)
    padded = np.concatenate([rgb, np.zeros((32, 2, 3), np.uint8)], axis=1)  # row padding (step > 3 width)
    assert np.array_equal(decode_checked(raw(padded, width=48, step=150), 32, 48), rgb)


def test_wrong_size_refused_unless_resizing():
    small = np.zeros((20, 30, 3), np.uint8)
    assert reason_of(check_image, small, 32, 48) == 'image_size'
    assert reason_of(decode_checked, raw(small), 32, 48) == 'image_size'
    assert reason_of(decode_checked, compressed(png(small)), 32, 48) == 'image_size'
    assert check_image(small, 32, 48, resize=True).shape == (20, 30, 3)  # the runner resizes it
    assert decode_checked(raw(small), 32, 48, resize=True).shape == (20, 30, 3)
    assert reason_of(check_image, np.zeros((0, 0, 3), np.uint8), 32, 48, resize=True) == 'image_empty'


@pytest.mark.parametrize('image, reason', [
    (np.zeros((0, 0, 3), np.uint8), 'image_empty'),
    (np.zeros((0, 48, 3), np.uint8), 'image_empty'),
    (np.zeros((32, 48), np.uint8), 'image_channels'),
    (np.zeros((32, 48, 4), np.uint8), 'image_channels'),
    (np.zeros((32, 48, 1), np.uint8), 'image_channels'),
    (np.zeros((2, 32, 48, 3), np.uint8), 'image_channels'),
    (np.zeros((32, 48, 3), np.float32), 'image_dtype'),
    (np.zeros((32, 48, 3), np.uint16), 'image_dtype'),
])
def test_bad_arrays_get_their_reason(image, reason):
    assert reason_of(check_image, image, 32, 48) == reason


@pytest.mark.parametrize('msg, reason', [
    (raw(np.zeros((0, 0, 3), np.uint8)), 'image_empty'),
    (SimpleNamespace(height=32, width=48, encoding='rgb8', step=144, data=array('B')), 'image_empty'),
    (compressed(b''), 'image_empty'),
    (compressed(b'\x00garbage, not a png' * 10), 'image_undecodable'),
    (compressed(png(np.zeros((32, 48, 3), np.uint8))[:40]), 'image_undecodable'),  # truncated header
    (raw(np.zeros((10, 48, 3), np.uint8), height=32), 'image_undecodable'),  # too few bytes for 32 rows
    (raw(np.zeros((32, 48, 3), np.uint8), step=100), 'image_undecodable'),  # step < 3 x width
    (raw(np.zeros((32, 48, 3), np.uint8), encoding='yuv422'), 'image_undecodable'),
    (raw(np.zeros((32, 48), np.uint8), 'mono8'), 'image_channels'),
    (raw(np.zeros((32, 48, 4), np.uint8), 'rgba8'), 'image_channels'),
    (raw(np.zeros((32, 48), np.uint16), '16UC1'), 'image_channels'),
])
def test_bad_messages_get_their_reason(msg, reason):
    assert reason_of(decode_checked, msg, 32, 48) == reason


def test_random_messages_are_decoded_or_refused_with_a_reason():
    rng = np.random.default_rng(8)
    good = png(rng.integers(0, 255, (32, 48, 3), dtype=np.uint8))
    encodings = ['rgb8', 'bgr8', 'mono8', 'rgba8', 'yuv422', '', '32FC1']
    seen = set()
    for _ in range(1500):
        if rng.random() < 0.4:
            kind = rng.integers(0, 3)
            data = (rng.integers(0, 256, rng.integers(0, 300), dtype=np.uint8).tobytes() if kind == 0 else
                    good[:rng.integers(0, len(good) + 1)] if kind == 1 else
                    bytes(b ^ (rng.random() < 0.01) * 255 for b in good))  # truncated or bit-flipped png
            msg = compressed(data, str(rng.choice(['png', 'jpeg', ''])))
        else:
            h, w = (int(v) for v in rng.choice([0, 1, 31, 32, 33, 48, 1000], 2))
            if rng.random() < 0.5:
                h, w = 32, 48
            step = int(rng.choice([0, 3 * w, 3 * w + 2, w, 4 * w, 1]))
            n = int(rng.choice([0, h * step, h * step - 1, 10, h * step + 7]))
            msg = SimpleNamespace(height=h, width=w, encoding=str(rng.choice(encodings)), step=step,
                                  data=array('B', rng.integers(0, 256, max(n, 0), dtype=np.uint8).tobytes()))
        try:
            img = decode_checked(msg, 32, 48, resize=bool(rng.random() < 0.3))
        except InputRefused as exc:
            assert exc.reason in REASONS and exc.reason.startswith('image_')
            seen.add(exc.reason)
            continue
        seen.add('ok')
        assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.size > 0
    assert {'ok', 'image_empty', 'image_undecodable', 'image_channels', 'image_size'} <= seen


def test_random_arrays_are_accepted_or_refused_with_a_reason():
    rng = np.random.default_rng(3)
    dtypes = [np.uint8, np.uint8, np.int8, np.uint16, np.float32, np.float64, bool]
    for _ in range(2000):
        shape = tuple(int(v) for v in rng.integers(0, 5, rng.integers(0, 5)))
        if rng.random() < 0.3:
            shape = (32, 48, 3)
        a = np.zeros(shape, dtype=dtypes[rng.integers(0, len(dtypes))])
        try:
            out = check_image(a, 32, 48, resize=bool(rng.random() < 0.5))
        except InputRefused as exc:
            assert exc.reason in REASONS and exc.reason.startswith('image_')
            continue
        assert out.ndim == 3 and out.shape[2] == 3 and out.dtype == np.uint8 and out.size > 0


# ---------------------------------------------------------------------------------------------------------------
# the log the node reports

def test_refusal_log_marks_inputs_bad_until_a_good_message():
    log = RefusalLog()
    assert log.counters() == {f'refused_{r}': 0 for r in REASONS} and log.flags() == ''
    assert log.refuse('joints', 'joints_non_finite') is True  # good -> bad
    assert log.refuse('joints', 'joints_count') is False  # still bad: counted, no new transition
    assert log.refuse('camera', 'image_size') is True
    assert log.counters()['refused_joints_non_finite'] == 1 and log.counters()['refused_joints_count'] == 1
    assert log.flags() == 'joints:joints_count,camera:image_size'
    assert 'joints (joints_count)' in log.describe()
    assert log.accept('joints') is True and log.accept('joints') is False
    assert log.accept('camera') is True and not log.bad and log.flags() == ''
    assert sum(log.counts.values()) == 3
    with pytest.raises(ValueError, match='unknown reason'):
        log.refuse('joints', 'bad_luck')
    with pytest.raises(ValueError, match='unknown reason'):
        InputRefused('bad_luck', 'x')
