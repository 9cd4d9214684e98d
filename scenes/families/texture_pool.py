"""Photographs of a texture pool (a family config's ``textures``) on a sampled scene.

:func:`draw_pool_textures` runs after the family's sampler, on a generator of its own
(``sample_scene`` seeds it with ``[seed, index, POOL_STREAM]``), so a pool changes the
textures of a sample and nothing else: geometry, poses, lights and the sensor are the
same with or without it.
"""

from __future__ import annotations

import numpy as np

from scenes.families.common import log_uniform
from scenes.families.config import PHOTO_SCALE, TexturePool
from scenes.material_library import HSV_SHARE, random_hsv
from scenes.photos import copy_name, file_sha256, pool_images
from scenes.spec import ObjectSpec
from scenes.texture_spec import MAX_PHOTO_SPAN

#: Third seed word of the pool's generator (the sampler's is ``[seed, index]``).
POOL_STREAM = 1
#: Range of the grey base colour a photo is multiplied by (its overall reflectance).
PHOTO_GREY = (0.7, 1.0)


def takes_photo(obj: ObjectSpec) -> bool:
    """Whether an object has a procedural texture on a diffuse or glossy surface (not
    metal, not transmissive, not a particle): the surfaces a pool may cover."""
    m = obj.material
    return (m.texture is not None and m.texture.type != "image" and m.metallic <= 0.5
            and m.transmission == 0.0 and not obj.is_particle)


def draw_pool_textures(objects: list[ObjectSpec], pool: TexturePool, rng: np.random.Generator,
                       width: int) -> list[dict]:
    """Give each surface that :func:`takes_photo`, with probability ``pool.probability``, a
    photo of the pool that no other object of the sample shows (while unused ones remain),
    at a random scale (log-uniform in ``pool.scale``, by default :data:`PHOTO_SCALE`; times
    ``pool.scale_width / width`` where the pool sets it, ``width`` the image's) and
    rotation, on a grey base colour, sometimes with a colour jitter. Replaces those objects
    of ``objects`` (the list is edited in place).

    Returns one record per photo placed: ``object`` (name), ``source`` (the pool file),
    ``sha256`` (of its bytes) and ``file`` (the copy in the sample folder,
    :func:`scenes.photos.copy_name`).
    """
    images = pool_images(pool.folder)
    per_width = 1.0 if pool.scale_width is None else pool.scale_width / width
    unused = list(range(len(images)))
    records = []
    for k, obj in enumerate(objects):
        if not takes_photo(obj) or rng.random() >= pool.probability or not unused:
            continue
        path = images[unused.pop(int(rng.integers(len(unused))))]
        digest = file_sha256(path)
        span = log_uniform(pool.scale or PHOTO_SCALE, rng) * per_width
        tex = {"type": "image", "path": str(path), "sha256": digest,
               "scale": min(span, MAX_PHOTO_SPAN),
               "rotation": float(rng.uniform(-180.0, 180.0))}
        if rng.random() < HSV_SHARE:
            tex["hsv"] = random_hsv(rng)
        grey = [float(rng.uniform(*PHOTO_GREY))] * 3
        objects[k] = obj.updated(material=obj.material.updated(base_color=grey, texture=tex))
        records.append({"object": obj.name, "source": str(path), "sha256": digest,
                        "file": copy_name(path, digest)})
    return records
