"""Feature extraction and tracking in rendered RGB images (OpenCV only; never depth or segmentation).

Usage, once per control period::

    from vservo_sim.vision import FeatureTracker, extraction_error

    tracker = FeatureTracker(feature_set, camera.intrinsics)   # or a list of Feature objects
    res = tracker.init(rgb0, cMo=cMo_guess)    # frame 0, from a rough pose (or s_guess, the stacked s)
    res = tracker.update(rgb, s_pred=None)     # next frames; s_pred optional (else constant velocity)
    if res.ok:
        s = res.s                              # stacked like the FeatureSet, normalized coordinates
    else:
        res.message                            # "frame 12: feature 0 (sphere) lost: the ellipse leaves the image"
    extraction_error(tracker.measured, res.s_measured, s_exact, camera.intrinsics)  # for summary.json

Each feature is measured as the feature the image sees for it (``Feature.measured()``: a selection of
components as its base, a reduced sphere as its full moments) by the extractor of that class
(:func:`.extractors.extractors`): a point (X, Y), a segment (Xc, Yc, l, alpha), a line (rho, theta), a
cylinder (rho1, theta1, rho2, theta2: two limbs, kept in the predicted order), a circle or sphere
(Xc, Yc, mu20, mu11, mu02, Eq. 14); then reduced to its own components. Lines follow Eq. 8,
``X cos(theta) + Y sin(theta) = rho``, oriented like the prediction (theta continuous from frame to
frame). A lost feature is reported with ``status == "lost"``, the frame index and the reason; ``s`` is then
``None``.

Edges: :meth:`FeatureTracker.init` works on the whole frame (LSD segments, Canny edge points refined to
sub-pixel), since its guess may be rough; :meth:`FeatureTracker.update` only searches along the normals of
the predicted lines and outlines (moving edges, :mod:`.moving_edges`), so that its cost follows the
features' length, not the image size.

Modules: :mod:`.moving_edges` (grey-level profiles along normals), :mod:`.lines` (sub-pixel edges, line
fits, LSD initialisation), :mod:`.ellipses`, :mod:`.segments`, :mod:`.points` (blob centroids),
:mod:`.extractors` (one per feature type), :mod:`.tracker`.
"""

from .ellipses import EllipseFit, fit_ellipse, track_ellipse
from .extractors import extractor_for, extractors
from .lines import EdgeMap, LineFit, edge_map, fit_line, lsd_segments, snap_to_lsd, track_line, track_lines
from .moving_edges import EdgeSamples, GreyImage, MovingEdges, search_normals
from .points import BlobFit, fit_blob
from .segments import SegmentFit, fit_segment, track_segment
from .tracker import (
    FeatureReport,
    FeatureTracker,
    TrackResult,
    UnknownFeatureKind,
    extraction_error,
)

__all__ = [
    "BlobFit",
    "EdgeMap",
    "EdgeSamples",
    "EllipseFit",
    "FeatureReport",
    "FeatureTracker",
    "GreyImage",
    "LineFit",
    "MovingEdges",
    "SegmentFit",
    "TrackResult",
    "UnknownFeatureKind",
    "edge_map",
    "extraction_error",
    "extractor_for",
    "extractors",
    "fit_blob",
    "fit_ellipse",
    "fit_line",
    "fit_segment",
    "lsd_segments",
    "search_normals",
    "snap_to_lsd",
    "track_ellipse",
    "track_line",
    "track_lines",
    "track_segment",
]
