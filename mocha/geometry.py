"""Camera-model warp of the right image into the left view (REMP's Eq. 8).

Conventions (the project's, see docs/architecture.md): OpenCV camera frame (x right, y down,
z forward), metres and pixels; pixel ``(u, v)`` has its centre at the continuous
coordinate ``(u + 0.5, v + 0.5)`` and ``K`` maps rays to continuous coordinates;
``X1 = R @ X0 + T`` (camera 0 = left = reference); left disparity is positive,
``x1 = x0 - d``, ``d = f * B / Z - doffs`` with ``Z`` the camera-z depth.

Calibration ``calib`` is ``None`` or a dict of float tensors for the full-resolution
images: ``K0``, ``K1`` ``(B, 3, 3)`` (pixels), ``R`` ``(B, 3, 3)``, ``T`` ``(B, 3)``
(metres).

Depth from disparity. The disparity relation is the rectified one,
``Z = fx0 * b / (d + doffs)`` with ``fx0 = K0[0, 0]``, ``doffs = K1[0, 2] - K0[0, 2]``
and ``b = |T|`` (Euclidean norm). For a rectified rig (``R = I``, ``T = (-B, 0, 0)``)
``b = B`` and this is the project's definition of disparity exactly; for a general rig
it *defines* the depth the predicted disparity stands for (the same relation the
renderer's ground truth uses), and ``R``, ``T``, ``K1`` then give the true
reprojection. The warp works with inverse depth ``rho = 1/Z = max(d + doffs, 0) /
(fx0 * b)``, so a pixel with ``d + doffs <= 0`` is a point at infinity (its
reprojection is ``K1 R K0^-1``), never a division by zero.

Reprojection. Each left pixel centre is back-projected to ``X0 = Z * K0^-1 [u+0.5,
v+0.5, 1]``, moved to ``X1 = R X0 + T`` and projected with ``K1``; scaling by ``rho``
this is ``x1 ~ K1 (R K0^-1 [u+0.5, v+0.5, 1] + rho T)``, the plane-induced homography
``K1 (R + T N^T / D) K0^-1`` of Eq. 8 with a fronto-parallel local plane ``N = (0, 0,
1)``, ``D = Z`` (written in the direction left pixel -> right image, i.e. for backward
warping). The right image is sampled bilinearly there (``grid_sample``,
``align_corners=False``, whose normalised -1 and +1 are the continuous coordinates 0
and ``W``, consistent with centres at +0.5).

Without calibration the rectified identity model is used: a pure horizontal shift,
right sample at ``(u + 0.5 - d, v + 0.5)``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

CALIB_KEYS = {"K0": (3, 3), "K1": (3, 3), "R": (3, 3), "T": (3,)}


def check_calib(calib: dict[str, torch.Tensor], batch: int) -> None:
    """Raise ``ValueError`` naming the key when ``calib`` lacks a key or has a bad shape."""
    for key, shape in CALIB_KEYS.items():
        if key not in calib:
            raise ValueError(f"calib: missing key {key!r} (needs {', '.join(CALIB_KEYS)})")
        got = tuple(calib[key].shape)
        if got != (batch, *shape):
            raise ValueError(f"calib[{key!r}]: shape {got}, expected {(batch, *shape)}")


def baseline(calib: dict[str, torch.Tensor]) -> torch.Tensor:
    """``|T|`` in metres, ``(B,)``."""
    return torch.linalg.vector_norm(calib["T"].float(), dim=-1)


def doffs(calib: dict[str, torch.Tensor]) -> torch.Tensor:
    """``K1[0, 2] - K0[0, 2]`` in pixels, ``(B,)``."""
    return calib["K1"][:, 0, 2].float() - calib["K0"][:, 0, 2].float()


def inverse_depth(disp: torch.Tensor, calib: dict[str, torch.Tensor]) -> torch.Tensor:
    """``rho = max(d + doffs, 0) / (fx0 * |T|)`` in 1/metres; ``disp`` ``(B, 1, H, W)``."""
    scale = (calib["K0"][:, 0, 0].float() * baseline(calib)).view(-1, 1, 1, 1)
    return (disp.float() + doffs(calib).view(-1, 1, 1, 1)).clamp(min=0) / scale


def disparity_to_depth(disp: torch.Tensor, calib: dict[str, torch.Tensor]) -> torch.Tensor:
    """Camera-z depth ``Z = fx0 * |T| / (d + doffs)`` in metres, ``(B, 1, H, W)``;
    ``+inf`` where ``d + doffs <= 0``."""
    return 1.0 / inverse_depth(disp, calib)


def _pixel_centres(h: int, w: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    v, u = torch.meshgrid(torch.arange(h, device=device, dtype=torch.float32) + 0.5,
                          torch.arange(w, device=device, dtype=torch.float32) + 0.5,
                          indexing="ij")
    return u, v


def right_coordinates(disp: torch.Tensor, calib: dict[str, torch.Tensor] | None):
    """Continuous right-image coordinates of every left pixel centre.

    disp: ``(B, 1, H, W)`` left disparity, pixels. Returns ``(x1, y1, front)``, each
    ``(B, H, W)``; ``front`` is False where the point is behind the right camera.
    """
    b, _, h, w = disp.shape
    u, v = _pixel_centres(h, w, disp.device)
    if calib is None:
        x1 = u - disp[:, 0].float()
        return x1, v.expand_as(x1), torch.ones_like(x1, dtype=torch.bool)
    k0 = calib["K0"].float()
    pix = torch.stack((u, v, torch.ones_like(u)), dim=0).reshape(3, -1)
    rays = torch.linalg.solve(k0, pix.expand(b, 3, h * w))
    rho = inverse_depth(disp, calib).reshape(b, 1, h * w)
    x = calib["R"].float() @ rays + calib["T"].float().unsqueeze(-1) * rho
    p = calib["K1"].float() @ x
    z = p[:, 2]
    front = z > 0
    z = torch.where(front, z, torch.ones_like(z))
    shape = (b, h, w)
    return (p[:, 0] / z).reshape(shape), (p[:, 1] / z).reshape(shape), front.reshape(shape)


def warp_right_to_left(right: torch.Tensor, disp: torch.Tensor,
                       calib: dict[str, torch.Tensor] | None = None):
    """Right image resampled into the left view by the predicted left disparity.

    right: ``(B, C, H, W)``; disp: ``(B, 1, H, W)`` pixels; calib: see module docstring,
    ``None`` for the pure horizontal shift. Returns ``(warped, valid)``: ``warped``
    ``(B, C, H, W)`` float32 (zero outside the right image) and ``valid``
    ``(B, 1, H, W)`` bool, True where the sample lies in front of the right camera and
    between the outermost right pixel centres (so no zero padding enters it).
    """
    _, _, h, w = right.shape
    with torch.autocast(device_type=right.device.type, enabled=False):
        x1, y1, front = right_coordinates(disp, calib)
        grid = torch.stack((2.0 * x1 / w - 1.0, 2.0 * y1 / h - 1.0), dim=-1)
        warped = F.grid_sample(right.float(), grid, mode="bilinear", padding_mode="zeros",
                               align_corners=False)
    inside = (x1 >= 0.5) & (x1 <= w - 0.5) & (y1 >= 0.5) & (y1 <= h - 0.5)
    return warped, (front & inside).unsqueeze(1)
