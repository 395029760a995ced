"""Parameter ranges of the synthetic generator ("profiles").

A profile is a frozen dataclass of (low, high) ranges and probabilities. ``default`` spans the
ranges of real plants and field captures; ``easy`` narrows them (little occlusion, straight
views, mild noise) for demos and debugging; ``hard`` widens them (strong droop, heavy occlusion,
more noise) for stress tests. ``field`` keeps the default ranges and turns on the field scene
(:mod:`sunkit.synth.field`): neighbouring plants with visible heads behind, beside and
in front of the target, and a leaf in front of the target's disc in a share of the scenes. The
field-scene fields (:data:`FIELD_KEYS`) are zero in the other profiles: their scenes draw nothing
for them and their ``to_dict`` leaves them out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from sunkit.errors import ValidationError

__all__ = ["Profile", "PROFILES", "FIELD_KEYS", "get_profile"]

Range = tuple[float, float]


@dataclass(frozen=True)
class Profile:
    """Ranges the generator samples from (lengths in mm, angles in degrees)."""

    name: str = "default"
    # head geometry
    diameter_mm: Range = (100.0, 300.0)
    thickness_mm: Range = (10.0, 65.0)
    thickness_diameter_coupling: float = 0.35  # 0 = independent of diameter, 1 = fully tied
    max_thickness_frac: float = 0.45  # thickness <= frac * diameter
    axis_ratio: Range = (0.93, 1.0)  # minor / major axis of the disc outline
    dome_frac: Range = (-0.035, 0.09)  # centre height above the rim plane / radius (negative = concave)
    band_taper: Range = (0.0, 0.05)  # radius reduction from band top to band bottom (fraction)
    back_depth_frac: Range = (0.15, 0.35)  # depth of the back (behind the band) / radius
    floret_spacing_mm: Range = (2.2, 3.4)
    # head pose
    tilt_deg: Range = (-65.0, 25.0)  # elevation of the head axis above the horizon (negative = droop)
    # ray florets (petals)
    n_petals: tuple[int, int] = (24, 56)
    petal_length_frac: Range = (0.22, 0.5)  # petal length / diameter
    petal_width_frac: Range = (0.26, 0.42)  # petal width / petal length
    petal_elevation_deg: Range = (-20.0, 20.0)  # start angle above the disc plane
    petal_droop_deg: Range = (0.0, 120.0)  # total bend towards the back along the petal
    petal_curl: Range = (-0.35, 0.35)  # cross-section curl (fraction of half width)
    petal_inset_mm: Range = (0.0, 9.0)  # how far inside the disc outline a petal starts
    petal_missing_prob: float = 0.08  # fraction of petals lost (gaps)
    # bracts (phyllaries) on the back, overlapping the lower rim
    n_bracts: tuple[int, int] = (30, 60)
    bract_cover_frac: Range = (0.1, 0.7)  # height covered on the band / band height
    bract_full_cover_prob: float = 0.14  # chance a bract covers the whole band height
    bract_gap_mm: Range = (1.5, 4.0)
    # scene
    n_leaves: tuple[int, int] = (2, 5)
    n_distractor_leaves: tuple[int, int] = (0, 6)
    ground_below_mm: Range = (900.0, 1900.0)
    # cameras
    front_off_axis_deg: Range = (0.0, 30.0)
    side_towards_front_deg: Range = (0.0, 30.0)
    distance_mm: Range = (350.0, 1200.0)
    roll_deg: Range = (-12.0, 12.0)
    # light and sensor
    sun_elevation_deg: Range = (15.0, 80.0)
    overcast_prob: float = 0.25
    exposure: Range = (0.75, 1.3)
    noise_scale: Range = (0.8, 1.3)  # multiplies the sensor's axial noise
    val_fraction: float = 0.1
    # field scene (all zero = off): neighbouring heads and a leaf in front of the target
    n_neighbour_heads: tuple[int, int] = (0, 0)  # neighbouring plants with a visible head
    neighbour_overlap_prob: float = 0.0  # a neighbour overlaps the target in the image of its reference camera
    neighbour_near_prob: float = 0.0  # the first neighbour is nearer the reference camera than the target
    neighbour_behind_mm: Range = (0.0, 0.0)  # depth behind the target along the reference view (negative: nearer)
    neighbour_near_mm: Range = (0.0, 0.0)  # how much nearer than the target a near neighbour is
    occluder_prob: float = 0.0  # a scene gets a leaf in front of the target's disc in one of its views
    occluder_hidden_frac: Range = (0.0, 0.0)  # share of the target's disc outline that leaf aims to hide
    max_hidden_frac: float = 0.0  # most of the outline neighbours and leaf may hide together, in any view

    @property
    def field_scene(self) -> bool:
        """Whether the profile draws neighbouring heads or a leaf in front of the target."""
        return self.n_neighbour_heads[1] > 0 or self.occluder_prob > 0.0

    def to_dict(self) -> dict:
        """Plain dict (tuples become lists) for ``synth_params.json``.

        The field-scene fields are left out of a profile that does not use the field scene
        (:attr:`field_scene` false), so its ``synth_params.json`` is that of a generator without them.
        """
        d = asdict(self)
        if not self.field_scene:
            for k in FIELD_KEYS:
                d.pop(k)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


#: the :class:`Profile` fields of the field scene (zero in ``default``, ``easy`` and ``hard``)
FIELD_KEYS = ("n_neighbour_heads", "neighbour_overlap_prob", "neighbour_near_prob", "neighbour_behind_mm",
              "neighbour_near_mm", "occluder_prob", "occluder_hidden_frac", "max_hidden_frac")


PROFILES: dict[str, Profile] = {
    "default": Profile(),
    "easy": replace(
        Profile(),
        name="easy",
        tilt_deg=(-20.0, 10.0),
        petal_droop_deg=(0.0, 40.0),
        petal_inset_mm=(0.0, 3.0),
        bract_cover_frac=(0.1, 0.4),
        bract_full_cover_prob=0.0,
        front_off_axis_deg=(0.0, 10.0),
        side_towards_front_deg=(5.0, 20.0),
        distance_mm=(400.0, 800.0),
        noise_scale=(0.6, 0.8),
        n_distractor_leaves=(0, 2),
    ),
    "hard": replace(
        Profile(),
        name="hard",
        tilt_deg=(-85.0, 35.0),
        petal_droop_deg=(30.0, 150.0),
        petal_inset_mm=(3.0, 14.0),
        bract_cover_frac=(0.3, 0.85),
        bract_full_cover_prob=0.25,
        distance_mm=(600.0, 1200.0),
        noise_scale=(1.2, 1.8),
        n_distractor_leaves=(3, 10),
    ),
    "field": replace(
        Profile(),
        name="field",
        n_neighbour_heads=(1, 4),
        neighbour_overlap_prob=0.5,
        neighbour_near_prob=0.3,
        neighbour_behind_mm=(-100.0, 900.0),
        neighbour_near_mm=(150.0, 450.0),
        occluder_prob=0.35,
        occluder_hidden_frac=(0.05, 0.33),
        max_hidden_frac=1.0 / 3.0,
    ),
}


def get_profile(name: str) -> Profile:
    """Return the named profile.

    Raises
    ------
    ValidationError
        If ``name`` is not one of :data:`PROFILES`.
    """
    try:
        return PROFILES[name]
    except KeyError:
        raise ValidationError(f"profile: expected one of {sorted(PROFILES)}, got {name!r}") from None
