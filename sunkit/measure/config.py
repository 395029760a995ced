"""Configuration of the measurement chain (one dataclass, YAML in and out)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from sunkit.errors import ValidationError

__all__ = ["MeasureConfig", "load_config", "save_config"]

_BUDGET_FIELDS = ("u_edge_disc_px", "u_edge_band_px", "u_depth_corr_px", "u_plane_corr_points", "u_axis_band",
                  "u_side_width", "u_hidden_outline")
_CHOICES = {
    "boundary": ("contour", "points"),
    "surface": ("quadric", "plane"),
    "diameter_method": ("ellipse", "hull", "circle"),
    "axis": ("auto", "disc", "band", "pca"),
    "band_model": ("cone", "cylinder"),
    "thickness_method": ("planes", "sectors", "curves", "extent"),
    "side_diameter_method": ("silhouette", "limbs", "radius", "extent"),
}


@dataclass(frozen=True)
class MeasureConfig:
    """Every parameter of :func:`sunkit.measure.measure_view` (lengths mm, angles degrees).

    The defaults are the method sunkit recommends; the other choices exist for ablations and for
    users who want the plain pipeline's behaviour (see ``benchmarks/accuracy_measure.py``).

    Attributes
    ----------
    boundary : {"contour", "points"}
        ``contour``: the region's 2-D boundary (sub-pixel) placed on the fitted surface by ray
        intersection; ``points``: the outermost back-projected depth points (plain pipeline).
    boundary_offset_px : float
        Outward shift of label-polygon boundaries (0 for polygons that trace the true outline; 0.5
        for polygons traced through boundary pixel centres). Raster masks always use pixel cracks.
    erode_px : int
        Border pixels dropped before interior depth is used for surface fits.
    outlier_window_px, outlier_k_mad, outlier_min_mm :
        Organised (pixel-neighbourhood) outlier test of :func:`sunkit.cloud.depth_inliers`.
    surface : {"quadric", "plane"}
        Model of the disc surface.
    robust_iters : int
        IRLS rounds of the surface fits.
    diameter_method : {"ellipse", "hull", "circle"}
        Which estimate becomes ``diameter_mm`` in a front view: the major axis of an ellipse fitted
        to the outer boundary (robust to petals that dent it), the maximum convex-hull diameter of
        the boundary, or the fitted circle's diameter. All three are reported.
    ellipse_inner_k : float
        Boundary points more than this many robust scales inside the fitted ellipse are treated as
        occlusion dents and ignored.
    envelope_tol_px : float
        Boundary points within this many pixels of the boundary's convex hull start the ellipse fit
        (the unoccluded outline).
    axis : {"auto", "disc", "band", "pca"}
        Head axis of a side view: the disc-surface normal of the same view (``disc``), the axis of a
        cylinder/cone fitted to the band (``band``), ``auto`` (disc when enough disc surface is
        visible, else band), or the band's least-variance PCA axis (plain pipeline).
    min_disc_points_axis : int
        Disc-surface inlier points needed for ``auto`` to take the disc normal.
    disc_axis_sparse : bool
        When the side view's disc surface has fewer than ``min_disc_points_axis`` inlier points (at
        grazing incidence its depth comes on scattered pixels, which the neighbourhood test of the
        inliers drops), its normal is fitted to every pixel with depth of the eroded disc mask, if
        there are that many (flag ``disc_axis_sparse``); else the axis comes from the band. Off in
        the class defaults (a model's side-view disc mask is too loose for it), on in those of
        label masks (:meth:`for_masks`).
    min_band_points_axis : int
        Band depth points needed to find the head axis from the band alone (no disc surface
        visible); with fewer the thickness is withheld (NaN, flag
        ``thickness_withheld_few_band_points``) and only the side diameter is reported. Label
        masks (:meth:`for_masks`) take 100, the default ``min_points``: a labelled band that can
        be measured at all gives its axis (``benchmarks/measurement.md``, candidate E).
    min_curve_points : int
        ``planes`` thickness: outline points needed on each of the band's two boundary planes.
        With fewer, one boundary (the disc margin or the back edge) is hidden, by petals or bracts
        along the whole visible band, and the thickness is withheld (NaN, flag
        ``thickness_withheld_boundary_hidden``); the side diameter is still reported.
    band_model : {"cone", "cylinder"}
        Surface of the rim band (cone = cylinder with a linear taper along the axis).
    thickness_method : {"planes", "sectors", "curves", "extent"}
        ``planes``: distance between the band's two boundary planes fitted to the unoccluded parts
        of its outline (one-sided robust; see ``sunkit.measure.thickness.fit_band_planes``);
        ``sectors``: both band boundary curves per azimuth sector, an upper quantile over sectors;
        ``curves``: the upper curve's upper quantile minus the lower curve's lower quantile (the
        curves may come from different sectors); ``extent``: the 1-99 % extent of the band points
        along the axis (plain pipeline).
    envelope_q : float
        ``planes`` thickness: the tail quantile of the per-sector extremes of the band outline that
        places each of the two boundary planes (0 = the outermost candidates; 0.03 in the class
        defaults, chosen on label masks, whose errors only ever shorten the band).
    axis_refine_iters : int
        Rounds of correcting the head axis so that the band's boundary curves become planar
        (then refitting the band surface with that axis); 0 = off.
    min_outline_points : int
        Band outline points on both boundary planes needed before the axis is corrected from them.
    axis_search_points : int
        At most this many band points (an even, deterministic stride through them) enter the
        band-surface fits of the axis search; the band surface of the chosen axis is then refitted
        to every point. 0 = every point throughout.
    sector_deg : float
        Azimuth sector width.
    limb_margin_deg : float
        Sectors within this angle of the silhouette (where the view ray grazes the band) are dropped.
    thickness_quantile : float
        Upper quantile of the per-sector thicknesses taken as the rim thickness (occlusion only
        shortens a sector, never lengthens it).
    side_diameter_method : {"silhouette", "limbs", "radius", "extent"}
        Side-view diameter: from the band's silhouette angle around the axis and its nearest depth
        (``silhouette``, no curvature fit), the distance of the silhouette rays from the fitted axis
        (``limbs``), twice the fitted radius, or the band points' lateral extent.
    silhouette_with_disc : bool
        The silhouette of a side view includes the disc-surface outline (same rim) besides the band.
    min_points : int
        Minimum interior depth points of a region.
    stray_margin : float
        Fragments (connected components) of a class mask whose median depth lies outside the depth
        range of the class's largest fragment widened by ``max(50 mm, stray_margin x head size)``
        are dropped before measuring, with their polygons (flag ``stray_fragments_dropped``): a
        segmentation model's stray pixels on the background would otherwise widen the outline.
        The head size is the long side of the box around both masks, in mm at the depth of
        their largest fragments. 0 = keep every fragment.
    stray_drop_no_depth : bool
        Also drop fragments other than the largest that hold no depth pixel at all (a model's
        speck on the sky, whose outline placed on the disc's fitted surface lands far from the
        head; same flag). On in the class defaults (a model's masks), off in those of label masks
        (:meth:`for_masks`: a person's polygons leave slivers without depth beside the disc that
        carry no error).
    min_fill : float
        Below this fraction of mask pixels with depth a ``low_depth_fill`` flag is raised.
    diameter_range_mm, thickness_range_mm : (float, float)
        Plausible sizes; outside them the view gets an ``implausible_*`` flag and fails (the value
        is quoted in ``error``).
    max_thickness_ratio : float
        A side view whose thickness exceeds this fraction of its own band width fails the same way.
    band_radius_consistency : (float, float)
        When the head axis comes from the band alone (no disc surface visible), the band's fitted
        diameter over its silhouette width must lie in this range, else the view fails
        (``band_axis_inconsistent``): a wrong axis spoils both.
    occluder_margin_mm : float
        A front view's disc outline point is *hidden* when a depth just outside it (3 or 6 px along
        the direction from the mask's centre) is nearer than the disc surface there by more than
        this: a leaf or a stem in front.
    max_hidden_outline : float
        When at least this share of the front outline is hidden, the view gets the flag
        ``outline_occluded``: part of its outline is the occluder's edge. Outline points with no
        depth beside them do not count (a sky beyond the sensor's range has none either).
    exclude_hidden_outline : bool
        Hidden outline points (``occluder_margin_mm``) are left out of the front view's ellipse fit,
        which then goes through the visible arc only (the occluder's edge would draw it in). Points
        with no depth beside them stay in. The side view's band planes still use every outline
        point (its hidden share is reported, ``outline_hidden_fraction``).
    min_visible_outline : float
        A front view whose visible outline (hidden points left out) covers less than this share
        of the directions around the fitted disc centre (``outline_visible_arc``) fails (flag
        ``outline_mostly_hidden``): the arc left is too short to place the outline, and the
        plant's diameter comes from its side view.
    ellipse_min_visible : float
        Below this visible arc, the circle fitted to the visible arc gives the front view's
        diameter instead of the ellipse's major axis (flag ``outline_circle_fit``). A disc's
        ellipticity is 0.93-0.97, so the circle reads about 3 % low; on the tuning set the ellipse
        through the visible arc stayed the better of the two down to the ``min_visible_outline``
        limit, hence 0 (never) by default.
    ellipse_consensus_px : float
        Front views whose mask the depth split cut (flag ``mask_depth_split``: a mask that ran into
        a neighbour also runs into the head's own petals, which lie at the disc's depth and stay):
        the ellipse fit starts from the largest set of outline points that one ellipse passes
        within this many pixels of (at the disc's distance), not from the outer envelope, and
        holds points outside it to the dents' threshold, so that those protrusions do not widen
        the fit; the hull guard then takes the hull of the points on the fit. 0 (the default) =
        off; other views are never affected.
    surface_frame_trim_k : float
        Front views: the disc surface's fit takes its frame (the plane whose normal is the height
        direction) from the points within this many robust scales of the median depth
        (:func:`sunkit.cloud.height_surface.fit_height_surface`, ``frame_trim_k``), so that the few
        pixels of a leaf or a neighbour that the mask spilled onto, far nearer or farther than the
        disc, cannot turn the fit's frame edge-on. 0 (the default) = every point sets it.
    exclude_hidden_band_outline : bool
        Side views: the band outline points that a nearer surface borders (a leaf or a neighbour's
        petals over the rim; the test of ``exclude_hidden_outline``, the head's own disc surface
        not counted) are left out of the band's boundary planes (flag
        ``band_outline_hidden_dropped``), so that the occluder's edge is not taken for the band's.
        Off by default.
    depth_split_margin_mm : float
        Mask pixels whose depth lies more than this off the disc surface along the line of sight
        are a touching neighbour's head (or another surface merged into the mask) and are removed
        before measuring, when they are at least ``depth_split_min_share`` of the mask (flag
        ``mask_depth_split``, share in ``mask_split_fraction``; :func:`sunkit.measure.occlusion.depth_split`).
        The disc surface is fitted to the mask's core: its largest part without a depth jump of more
        than ``depth_split_jump_mm`` between neighbouring pixels. 0 = off.
    depth_split_jump_mm : float
        Depth step between neighbouring pixels that separates two surfaces, mm.
    depth_split_min_share : float
        Smallest share of a mask that the depth split removes. 0.01: a model's front mask that ran
        1-3 % onto a head behind the target read up to 21 % large on the sets that judged it (67 %
        on one where it was found), because its outline points are placed on the disc's fitted
        surface at the spill's image positions; on 640 new tuning plants 0.01 against the earlier
        0.03 moved eight fronts, seven for the better (``benchmarks/field.md``, "A spill onto a head
        behind, under 3 % of the mask").
    depth_split_count_barriers : bool
        Whether the depth split's first check (is there enough outside the mask's depth core to
        look at?) counts the depth pixels that are barriers (a neighbour more than
        ``depth_split_jump_mm`` away in depth) too; a thin spill onto a nearer leaf is mostly
        barrier. What is removed is decided as without it. On by default: on 800 new tuning
        plants it moved one front view's diameter (+9.2 to +0.2 %) and nothing else, on 960 others
        three, all for the better (``benchmarks/field.md``, "The depth split's count of what
        departs").
    depth_split_open_frac : float
        After a depth split, the kept mask is opened by a disc of this radius over its equivalent
        radius, so that a strip at the disc's depth that joined the two heads (a stem) leaves the
        outline (:func:`sunkit.measure.occlusion.open_split_mask`); 0 = off.
    band_radius_refit_ratio : float
        With the disc-normal axis, a band whose fitted diameter exceeds this multiple of its
        silhouette width (a short band fitted too flat) is refitted with the silhouette radius; the
        refit is kept (``band_radius_from_silhouette``) when its outline curves are the more planar
        of the two (petals hiding the flanks narrow the silhouette too).
    u_edge_disc_px : float
        Uncertainty budget (:mod:`sunkit.measure.uncertainty`): standard uncertainty of the disc
        outline's position at each end of a front view's diameter, pixels (boundary localisation;
        times the pixel footprint z / fx, mm). 0.12 for label masks; a model's masks
        (:meth:`for_masks`) 1.0, where the model places the outline.
    u_edge_band_px : float
        Budget: standard uncertainty of each of the band's boundary curves (and of the side
        silhouette's edges), pixels. 0.6 for label masks; a model's masks 4.0.
    u_depth_corr_px : float
        Budget: pixels over which depth noise is correlated (N interior points average it down by
        √(u_depth_corr_px / N)); 25, a 5 x 5 stereo matching window.
    u_plane_corr_points : float
        Budget: band outline points over which the residuals about a boundary plane are correlated.
    u_axis_band : float
        Budget: relative uncertainty of a thickness whose head axis came from the band alone.
    u_side_width : float
        Budget: relative uncertainty of a side view's diameter (it sees one width of the head).
    u_hidden_outline : float
        Budget: relative uncertainty of a front view's diameter per unit of h / (1 - h), h = 1 -
        ``outline_visible_arc`` the hidden share of its outline (the ellipse is fitted to the
        visible arc only).
    """

    boundary: str = "contour"
    boundary_offset_px: float = 0.0
    erode_px: int = 2
    outlier_window_px: int = 5
    outlier_k_mad: float = 4.0
    outlier_min_mm: float = 1.0
    surface: str = "quadric"
    robust_iters: int = 5
    diameter_method: str = "ellipse"
    ellipse_inner_k: float = 3.0
    envelope_tol_px: float = 1.0
    axis: str = "auto"
    min_disc_points_axis: int = 400
    disc_axis_sparse: bool = False
    min_band_points_axis: int = 200
    min_curve_points: int = 5
    band_model: str = "cone"
    thickness_method: str = "planes"
    envelope_q: float = 0.03
    axis_refine_iters: int = 2
    min_outline_points: int = 15
    axis_search_points: int = 3000
    sector_deg: float = 4.0
    limb_margin_deg: float = 25.0
    thickness_quantile: float = 0.85
    side_diameter_method: str = "silhouette"
    silhouette_with_disc: bool = True
    min_points: int = 100
    stray_margin: float = 0.6
    stray_drop_no_depth: bool = True
    min_fill: float = 0.5
    diameter_range_mm: tuple[float, float] = (50.0, 400.0)
    thickness_range_mm: tuple[float, float] = (3.0, 100.0)
    max_thickness_ratio: float = 0.6
    occluder_margin_mm: float = 30.0
    max_hidden_outline: float = 0.1
    exclude_hidden_outline: bool = True
    min_visible_outline: float = 0.35
    ellipse_min_visible: float = 0.0
    ellipse_consensus_px: float = 0.0
    surface_frame_trim_k: float = 0.0
    exclude_hidden_band_outline: bool = False
    depth_split_margin_mm: float = 30.0
    depth_split_jump_mm: float = 15.0
    depth_split_min_share: float = 0.01
    depth_split_count_barriers: bool = True
    depth_split_open_frac: float = 0.05
    band_radius_consistency: tuple[float, float] = (0.6, 1.6)
    band_radius_refit_ratio: float = 1.2
    u_edge_disc_px: float = 0.12
    u_edge_band_px: float = 0.6
    u_depth_corr_px: float = 25.0
    u_plane_corr_points: float = 50.0
    u_axis_band: float = 0.1
    u_side_width: float = 0.04
    u_hidden_outline: float = 0.03

    def __post_init__(self) -> None:
        for name, allowed in _CHOICES.items():
            v = getattr(self, name)
            if v not in allowed:
                raise ValidationError(f"MeasureConfig.{name}: expected one of {allowed}, got {v!r}")
        if self.outlier_window_px not in (3, 5):
            raise ValidationError(f"MeasureConfig.outlier_window_px: expected 3 or 5, got {self.outlier_window_px}")
        if not 0.0 < self.thickness_quantile <= 1.0:
            raise ValidationError(
                f"MeasureConfig.thickness_quantile: expected a value in (0, 1], got {self.thickness_quantile}"
            )
        if self.stray_margin < 0:
            raise ValidationError(f"MeasureConfig.stray_margin: expected >= 0, got {self.stray_margin}")
        if self.axis_search_points < 0:
            raise ValidationError(f"MeasureConfig.axis_search_points: expected >= 0, got {self.axis_search_points}")
        if self.min_curve_points < 0:
            raise ValidationError(f"MeasureConfig.min_curve_points: expected >= 0, got {self.min_curve_points}")
        if self.occluder_margin_mm <= 0:
            raise ValidationError(f"MeasureConfig.occluder_margin_mm: expected > 0, got {self.occluder_margin_mm}")
        if not 0.0 < self.max_hidden_outline <= 1.0:
            raise ValidationError(
                f"MeasureConfig.max_hidden_outline: expected a fraction in (0, 1], got {self.max_hidden_outline}"
            )
        for name in ("min_visible_outline", "ellipse_min_visible", "depth_split_min_share", "depth_split_open_frac"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValidationError(f"MeasureConfig.{name}: expected a fraction in [0, 1], got {getattr(self, name)}")
        if not self.surface_frame_trim_k >= 0:
            raise ValidationError(
                f"MeasureConfig.surface_frame_trim_k: expected >= 0 (0 = off), got {self.surface_frame_trim_k}"
            )
        if not self.ellipse_consensus_px >= 0:
            raise ValidationError(
                f"MeasureConfig.ellipse_consensus_px: expected >= 0 (0 = off), got {self.ellipse_consensus_px}"
            )
        if not self.depth_split_margin_mm >= 0:
            raise ValidationError(
                f"MeasureConfig.depth_split_margin_mm: expected >= 0 (0 = off), got {self.depth_split_margin_mm}"
            )
        if not self.depth_split_jump_mm > 0:
            raise ValidationError(f"MeasureConfig.depth_split_jump_mm: expected > 0, got {self.depth_split_jump_mm}")
        for name in ("exclude_hidden_band_outline", "depth_split_count_barriers"):
            if not isinstance(getattr(self, name), bool):
                raise ValidationError(f"MeasureConfig.{name}: expected true or false, got {getattr(self, name)!r}")
        if not isinstance(self.exclude_hidden_outline, bool):
            raise ValidationError(
                f"MeasureConfig.exclude_hidden_outline: expected true or false, got {self.exclude_hidden_outline!r}"
            )
        for name in _BUDGET_FIELDS:
            if not getattr(self, name) >= 0:
                raise ValidationError(f"MeasureConfig.{name}: expected >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.envelope_q < 0.5:
            raise ValidationError(f"MeasureConfig.envelope_q: expected a quantile in [0, 0.5), got {self.envelope_q}")
        if self.sector_deg <= 0 or self.erode_px < 0 or self.min_points < 3:
            raise ValidationError("MeasureConfig: sector_deg must be > 0, erode_px >= 0, min_points >= 3")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (tuples as lists), e.g. for YAML or a run's provenance."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MeasureConfig:
        """Build from a dict (unknown keys are an error; lists become tuples)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValidationError(f"MeasureConfig: unknown key(s) {unknown}; expected some of {sorted(names)}")
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(**kw)

    def replace(self, **changes: Any) -> MeasureConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)

    @classmethod
    def for_masks(cls, masks: str, **changes: Any) -> MeasureConfig:
        """The defaults for one mask source, with ``changes`` applied.

        Parameters
        ----------
        masks : {"labels", "model"}
            Label masks (annotations: the outlines are where they are drawn) turn on
            ``disc_axis_sparse``, off ``stray_drop_no_depth`` and lower ``min_band_points_axis`` to
            100, with the class defaults' uncertainty constants; a model's masks keep those class
            defaults (its side-view disc mask is too loose for a normal from scattered depth, its
            specks on the sky are errors, and a band axis from few of its points reads worse) but
            place their outlines less exactly than a label: their boundary constants
            ``u_edge_disc_px`` 1.0 and ``u_edge_band_px`` 4.0 px were chosen on model-mask tuning
            runs (``benchmarks/measurement.md``, "A model's masks").
        **changes
            Fields to set on top.
        """
        if masks not in _MASK_DEFAULTS:
            raise ValidationError(f"MeasureConfig.for_masks: expected one of {sorted(_MASK_DEFAULTS)}, got {masks!r}")
        return cls(**{**_MASK_DEFAULTS[masks], **changes})


_MASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "labels": {"disc_axis_sparse": True, "stray_drop_no_depth": False, "min_band_points_axis": 100},
    "model": {"u_edge_disc_px": 1.0, "u_edge_band_px": 4.0},
}
"""What :meth:`MeasureConfig.for_masks` changes from the class defaults, per mask source."""


def load_config(path: str | Path, masks: str | None = None) -> MeasureConfig:
    """Read a MeasureConfig from YAML; missing keys take the defaults (of ``masks``'s source when
    given, :meth:`MeasureConfig.for_masks`)."""
    import yaml

    raw = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(raw, dict):
        raise ValidationError(f"{path}: expected a YAML mapping of MeasureConfig fields")
    config = MeasureConfig.from_dict(raw)  # checks the keys and values, lists made tuples
    if masks is None:
        return config
    return MeasureConfig.for_masks(masks, **{k: getattr(config, k) for k in raw})


def save_config(path: str | Path, config: MeasureConfig) -> None:
    """Write a MeasureConfig as YAML (sorted keys)."""
    import yaml

    Path(path).write_text(yaml.safe_dump(config.to_dict(), sort_keys=True))
