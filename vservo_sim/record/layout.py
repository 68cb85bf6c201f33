"""The viewer layout sent with a recording: the paper's Figure 6."""

from __future__ import annotations

import rerun.blueprint as rrb

from .entities import COND_J, ERROR, ERROR_NORM, EXTRA, IMAGE, MEASUREMENT_ERROR, QDOT, T_S_SERIES, TERMS, WORLD


def blueprint() -> rrb.Blueprint:
    """The Figure 6 layout: top the 3D scene (targets, camera frustum and path, robot), middle the image
    with the current, desired and true features, bottom errors, error norm and, in tabs, T_S, the joint
    velocities, cond(J), the measurement error and any other series."""
    image_view = rrb.Spatial2DView(origin=IMAGE, name="image")
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(origin=ERROR, name="s - s_d"),
        rrb.TimeSeriesView(origin=ERROR_NORM, name="||s - s_d||"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin=T_S_SERIES, name="T_S"),
            rrb.TimeSeriesView(origin=QDOT, name="qdot"),
            rrb.TimeSeriesView(origin=COND_J, name="cond(J)"),
            rrb.TimeSeriesView(origin=MEASUREMENT_ERROR, name="s - s_true"),
            rrb.TimeSeriesView(origin=TERMS, name="3D terms"),
            rrb.TimeSeriesView(
                origin=EXTRA, contents=["+ $origin/**", "- $origin/qdot/**", "- $origin/cond_J", "- $origin/terms/**"],
                name="other",
            ),
        ),
    )
    layout = rrb.Vertical(
        rrb.Spatial3DView(origin=WORLD, name="scene"), image_view, plots, row_shares=[3.0, 3.0, 2.0]
    )
    return rrb.Blueprint(layout, collapse_panels=True)
