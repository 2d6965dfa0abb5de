"""The policy's image preprocessing at the ROS edge, without torch.

The policy reads every stream as an RGB uint8 image of its configured size (``PolicyConfig.image_height`` x
``image_width``), resized with area interpolation; training does the same once at load
(``exact.policy.normalize.prepare_image``, which this matches pixel for pixel). Scaling to [0, 1] and the
ImageNet mean/std normalisation happen inside the policy runner (``images_to_tensor``), never on the topic.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def preprocess_image(image: np.ndarray, height: int, width: int, name: str = 'image') -> np.ndarray:
    """An H x W x 3 uint8 RGB image resized to (height, width) [px] with area interpolation (as is if equal)."""
    if height < 1 or width < 1:
        raise ValueError(f'{name}: target size must be positive, got {height}x{width}')
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f'{name}: expected an H x W x 3 uint8 image, got {image.dtype} {image.shape}')
    if image.shape[:2] == (height, width):
        return image
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class ImagePreprocess:
    """The policy's input size for one image stream.

    Attributes:
        height: output height [px] (the policy config's ``image_height``).
        width: output width [px] (the policy config's ``image_width``).
    """

    height: int = 480
    width: int = 640

    def __post_init__(self) -> None:
        for name in ('height', 'width'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 8 <= v <= 8192:
                raise ValueError(f'{name}: must be an integer in [8, 8192] [px], got {v!r}')

    def __call__(self, image: np.ndarray, name: str = 'image') -> np.ndarray:
        """:func:`preprocess_image` to this size."""
        return preprocess_image(image, self.height, self.width, name)


def camera_intrinsics(height: int, width: int) -> np.ndarray:
    """K (3, 3) of the simulated front camera (``params/machine/sensors.yaml``) rendered at height x width [px]
    (optical frame: x right, y down, z forward; pixel centres at integers)."""
    from dataclasses import replace

    from exact.machine.params import load_excavator
    from exact.world.camera import Camera
    from exact.world.worksite import load_sensors_config

    config = replace(load_sensors_config().camera, height=int(height), width=int(width))
    return Camera(load_excavator(), config).intrinsics()


def resized_intrinsics(k: np.ndarray, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """K (3, 3) of an image of size ``src_hw`` resized to ``dst_hw`` [px] as :func:`preprocess_image` does
    (each axis scaled about the pixel edges: u' + 0.5 = s (u + 0.5))."""
    sy, sx = dst_hw[0] / src_hw[0], dst_hw[1] / src_hw[1]
    k = np.asarray(k, dtype=np.float64)
    if k.shape != (3, 3) or not np.all(np.isfinite(k)) or min(*src_hw, *dst_hw) < 1:
        raise ValueError(f'need a finite (3, 3) K and positive sizes, got K {k.shape}, {src_hw} -> {dst_hw}')
    out = k.copy()
    out[0, 0], out[0, 1], out[0, 2] = k[0, 0] * sx, k[0, 1] * sx, (k[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = k[1, 1] * sy, (k[1, 2] + 0.5) * sy - 0.5
    return out
