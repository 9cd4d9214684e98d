"""The object tags with a meaning to the ground truth (other tags are kept and ignored).

``thin``: a thin structure (wire, rod, fence bar, twig), in the THIN mask. ``particle``:
a raindrop, flake or droplet, not in the geometric ground truth. ``view0`` / ``view1``:
the object exists only for that camera (lens droplets; such objects must also be
particles). Scene objects read them through ``ObjectSpec.is_thin``, ``is_particle`` and
``in_view`` (:mod:`scenes.spec`); builders and samplers write them with these names.
"""

THIN, PARTICLE = "thin", "particle"
#: The per-camera tags, indexed by view (0 left, 1 right).
VIEW_TAGS = ("view0", "view1")
